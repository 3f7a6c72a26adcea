#!/bin/sh
# SPDX-License-Identifier: MIT
# Runs the standard benchmark set and writes docs/bench.md (make bench).
# Usage: bench/run_bench.sh BUILD_DIR SIMD_CHOICE [effects]
# Every line runs scalar, SIMD on 1 thread and SIMD on 2 threads side by side
# in one process (alternating step by step), so ratios survive a noisy machine.
# The last section is the effect cost table (every combination of viscosity,
# surface tension and adhesion, each backend, all side by side in one process
# per scene). With the third argument `effects` (make bench-effects) only that
# section is measured, and it replaces the one in docs/bench.md (or is added
# at the end), leaving the rest of the file as it was.
set -eu
bin="$1/sph_bench"
simd="${2:-unknown}"
part="${3:-all}"
case "$part" in all | effects) ;; *)
    echo "run_bench.sh: third argument must be 'effects' (or nothing)" >&2
    exit 2
    ;;
esac
out=docs/bench.md
tmp=$(mktemp)
ratios=$(mktemp)
cmds=$(mktemp)
# BACKENDS: the comma list each row set runs side by side (default scalar,simd,
# plus opencl when the build has it and a platform exists); threads 1 and 2.
if [ -z "${BACKENDS:-}" ]; then
    BACKENDS=scalar,simd
    "$bin" --scene dam2d --n 200 --steps 1 --warmup 0 --backend opencl >/dev/null 2>&1 && BACKENDS=scalar,simd,opencl
fi

# The effect cost section, written to $1: ms per step of each effect
# combination on each backend (SIMD on 1 thread), side by side in one
# process per scene, and the effect passes' own times.
EFFECT_SETS="none viscosity surface_tension adhesion viscosity,surface_tension viscosity,adhesion surface_tension,adhesion viscosity,surface_tension,adhesion"
effect_section() {
    fout="$1"
    fjson=$(mktemp)
    fcmds=$(mktemp)
    fargs=""
    for e in $EFFECT_SETS; do fargs="$fargs --effects $e"; done
    for sc in "dam2d --n 16384 --steps 40 --warmup 5" "dam3d --n 16384 --steps 16 --warmup 2"; do
        # shellcheck disable=SC2086 # word splitting is wanted here
        set -- --scene $sc $fargs --backend "$BACKENDS" --threads 1
        echo "sph_bench $*" >> "$fcmds"
        echo "\$ sph_bench $*" >&2
        "$bin" "$@" --json 2>/dev/null | grep '"scene"' >> "$fjson"
    done
    {
        echo "<!-- effect-cost:begin (bench/run_bench.sh; \`make bench-effects\` remakes only this section) -->"
        echo "## Effect cost"
        echo
        echo "Milliseconds per step (one substep; median) of the dam-break scenes with each"
        echo "combination of effects, per backend, every combination and backend side by side"
        echo "in one process per scene (alternating step by step), so the differences are the"
        echo "effects' cost, not the machine's load. Default def (Wendland C2, h = 2.1 dx,"
        echo "gamma = beta = 1); SIMD on 1 thread; OpenCL on PoCL (the CPU) when listed."
        echo "\"x none\" is the ratio to the same backend's run without effects; \"effect passes"
        echo "ms\" is the mean time of the effects' own passes in those steps (viscosity, normals,"
        echo "surface tension, adhesion; on OpenCL device time, with viscosity inside the"
        echo "pressure kernel), which a loaded machine disturbs less than the whole step."
        echo
        echo "- machine: $(lscpu | sed -n 's/^Model name: *//p' | head -1), $(nproc) cores, shared"
        echo "- load while measuring: $(cut -d' ' -f1-3 /proc/loadavg) (1/5/15 min)"
        echo "- commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown); build: SIMD=$simd; date: $(date -u +%Y-%m-%d)"
        echo
        sed -e 's/[{}"]//g' "$fjson" | awk -F, '{
            for (i = 1; i <= NF; i++) { split($i, kv, ":"); v[kv[1]] = kv[2] }
            s = v["scene"] " (" v["n"] ")"; e = v["effects"]; b = v["backend"]
            if (!(s in seen_s)) { seen_s[s] = 1; scenes[ns++] = s }
            if (!(e in seen_e)) { seen_e[e] = 1; effs[ne++] = e }
            if (!(b in seen_b)) { seen_b[b] = 1; bes[nbe++] = b; isa[b] = v["isa"] }
            ms[s, e, b] = v["ms_per_step"]
            fxms[s, e, b] = v["ms_viscosity"] + v["ms_normals"] + v["ms_surface_tension"] + v["ms_adhesion"]
        } END {
            printf "| scene | effects |"
            for (k = 0; k < nbe; k++) printf " %s (%s) ms/step | x none | effect passes ms |", bes[k], isa[bes[k]]
            printf "\n|---|---|"
            for (k = 0; k < nbe; k++) printf "---|---|---|"
            printf "\n"
            for (i = 0; i < ns; i++) for (j = 0; j < ne; j++) {
                printf "| %s | %s |", scenes[i], effs[j]
                for (k = 0; k < nbe; k++) {
                    m = ms[scenes[i], effs[j], bes[k]]; base = ms[scenes[i], "none", bes[k]]
                    r = base > 0 ? sprintf("%.2f", m / base) : "-"
                    printf " %.2f | %s | %.2f |", m, r, fxms[scenes[i], effs[j], bes[k]]
                }
                printf "\n"
            }
        }'
        echo
        echo "Each run's passes (mean ms per step):"
        echo
        echo "| scene | particles | effects | backend | isa | ms/step | x none | normals | surface_tension | adhesion | viscosity | pressure | density |"
        echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        sed -e 's/[{}"]//g' "$fjson" | awk -F, '{
            for (i = 1; i <= NF; i++) { split($i, kv, ":"); v[kv[1]] = kv[2] }
            key = v["scene"] " " v["backend"]
            if (v["effects"] == "none") base[key] = v["ms_per_step"]
            ratio = (key in base) && base[key] > 0 ? sprintf("%.2f", v["ms_per_step"] / base[key]) : "-"
            printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n",
                v["scene"], v["n"], v["effects"], v["backend"], v["isa"], v["ms_per_step"], ratio,
                v["ms_normals"], v["ms_surface_tension"], v["ms_adhesion"], v["ms_viscosity"],
                v["ms_pressure"], v["ms_density"] }'
        echo
        echo "Pass columns: mean ms per step (OpenCL: device time of the pass's kernels). On"
        echo "OpenCL and SIMD (WCSPH) the viscosity sum runs in the pressure pass's loop, so"
        echo "viscosity shows about 0 and its time is in pressure."
        echo "Without adhesion the adhesion pass is not in the pipeline (0), and so on."
        echo
        echo "Commands (from the repository root, after \`make bench\` built the binary):"
        echo
        echo '```'
        sed -e "s|^sph_bench|$bin|" "$fcmds" | sed -e 's/$/ --json/'
        echo '```'
        echo "<!-- effect-cost:end -->"
    } > "$fout"
    rm -f "$fjson" "$fcmds"
}

if [ "$part" = effects ]; then
    sec=$(mktemp)
    effect_section "$sec"
    if grep -q '^<!-- effect-cost:begin' "$out" 2>/dev/null; then
        # replace the old section in place
        awk -v secfile="$sec" '
            /^<!-- effect-cost:begin/ { while ((getline line < secfile) > 0) print line; skip = 1; next }
            /^<!-- effect-cost:end/ { skip = 0; next }
            !skip { print }' "$out" > "$out.tmp"
        mv "$out.tmp" "$out"
    else
        { [ -f "$out" ] && cat "$out" && echo; cat "$sec"; } > "$out.tmp"
        mv "$out.tmp" "$out"
    fi
    rm -f "$sec" "$tmp" "$ratios" "$cmds"
    echo "wrote the effect cost section of $out"
    exit 0
fi
# the frame table section of the old file, read before the file is rewritten
frames_sec=$(mktemp)
if [ -f "$out" ]; then
    awk '/^<!-- frame-table:begin/ { on = 1 } on { print } /^<!-- frame-table:end/ { on = 0 }' "$out" > "$frames_sec"
fi
run() {
    echo "sph_bench $* --backend $BACKENDS --threads 1,2 --json" >> "$cmds"
    echo "\$ sph_bench $* --backend $BACKENDS --threads 1,2" >&2
    "$bin" "$@" --backend "$BACKENDS" --threads 1,2 --json 2>/dev/null > "$tmp.one"
    grep '"scene"' "$tmp.one" >> "$tmp"
    grep '"ratio"' "$tmp.one" | sed "s/^/$1 $2 $3 $4: /" >> "$ratios" || true
}
# A cold OpenCL build: PoCL's disk cache off, so this is the compile a new
# machine pays once (later processes hit ~/.cache/pocl).
cold=""
case "$BACKENDS" in *opencl*)
    for sc in dam2d dam3d; do
        c=$(POCL_KERNEL_CACHE=0 "$bin" --scene $sc --n 200 --steps 1 --warmup 0 --backend opencl --json 2>/dev/null |
            sed -n 's/.*"build_first_s":\([0-9.]*\).*/\1/p')
        cold="$cold $sc ${c}s"
    done ;;
esac
# The OpenCL target (issue 4): PoCL within 2x of SIMD on the 2 cores, the
# issue's own command, side by side (medians of steps alternating in one process).
vs=$(mktemp)
case "$BACKENDS" in *opencl*)
    for sc in "dam2d --steps 30 --warmup 5" "dam3d --steps 10 --warmup 2"; do
        set -- --scene $sc --n 65536 --backend simd,opencl --threads 2 --json
        echo "\$ sph_bench $*" >&2
        echo "$bin $*" >> "$vs.cmd"
        "$bin" "$@" 2>/dev/null > "$vs.one"
        grep '"scene"' "$vs.one" | sed -e 's/,"ms_normals.*/}/' >> "$vs"
        grep '"ratio"' "$vs.one" | sed -e "s/^/${sc%% *} 65536: /" >> "$vs.ratio"
    done ;;
esac
run --scene dam2d --n 16384 --steps 60 --warmup 10
run --scene dam2d --n 65536 --steps 30 --warmup 5
run --scene dam2d --n 262144 --steps 10 --warmup 2
run --scene dam3d --n 16384 --steps 20 --warmup 3
run --scene dam3d --n 65536 --steps 8 --warmup 2
run --scene dam3d --n 262144 --steps 4 --warmup 1
{
    echo "# Benchmarks"
    echo
    # the frame table (bench/run_frames.sh) comes first and is kept as it was
    if [ -s "$frames_sec" ]; then
        cat "$frames_sec"
        echo
    fi
    echo "## Per substep (a diagnostic)"
    echo
    echo "Made by \`make bench\` (bench/run_bench.sh): median wall time of one substep"
    echo "(\`sph_world_step\` with one substep), default def (Wendland C2, h = 2.1 dx),"
    echo "dam-break scene, pressure + viscosity. Each command below ran every backend"
    echo "($BACKENDS) with 1 and 2 host threads (the built-in pool) in one process,"
    echo "alternating step by step; the ratios are of those side-by-side medians."
    echo
    echo "- machine: $(lscpu | sed -n 's/^Model name: *//p' | head -1), $(nproc) cores"
    echo "- load while measuring: $(cut -d' ' -f1-3 /proc/loadavg) (1/5/15 min); the machine is shared"
    echo "- commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
    echo "- build: \`make bench\` = SIMD=$simd for the SIMD files (-O3; the isa column is what it selected), the rest -O2, all -ffp-contract=off, no -ffast-math"
    echo "- date: $(date -u +%Y-%m-%d)"
    echo
    echo "| scene | dim | particles | backend | isa | threads | neighbours | ms/step | ns/particle/step | bytes/particle at capacity | sort | density | pressure | viscosity | integrate |"
    echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    grep '"scene"' "$tmp" | sed -e 's/[{}"]//g' | awk -F, '{
        for (i = 1; i <= NF; i++) { split($i, kv, ":"); v[kv[1]] = kv[2] }
        printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n",
            v["scene"], v["dim"], v["n"], v["backend"], v["isa"], v["threads"], v["neighbors"],
            v["ms_per_step"], v["ns_per_particle_step"], v["bytes_per_particle"], v["ms_sort"],
            v["ms_density"], v["ms_pressure"], v["ms_viscosity"], v["ms_integrate"] }'
    echo
    echo "Pass columns are mean ms per step (on OpenCL: device time from profiling events)."
    echo "On OpenCL and on SIMD (WCSPH) the viscosity sum runs in the pressure pass's loop,"
    echo "so its time is in pressure and viscosity shows about 0."
    if grep -q '"k_density"' "$tmp"; then
        echo
        echo "OpenCL on PoCL (the CPU: its own 2 worker threads; the \`threads\` column above is"
        echo "the host threads of the CPU paths). Program build: first in the process (PoCL's"
        echo "disk cache warm), cached (a second world with the same options: the in-process"
        echo "cache), and cold with POCL_KERNEL_CACHE=0:$cold. Device ms per step of each kernel:"
        echo
        echo "| scene | particles | build first s | build cached s | hash_count | scan (3) | scatter | bucket_sort | reorder | density | pressure | reduce_pre | integrate | reduce_post | compact | fill | copy |"
        echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        grep '"k_density"' "$tmp" | sed -e 's/[{}"]//g' | awk -F, '{
            for (i = 1; i <= NF; i++) { split($i, kv, ":"); v[kv[1]] = kv[2] }
            printf "| %s | %s | %s | %s | %s | %.4f | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n",
                v["scene"], v["n"], v["build_first_s"], v["build_cached_s"], v["k_hash_count"],
                v["k_scan_chunks"] + v["k_scan_sums"] + v["k_scan_apply"], v["k_scatter"], v["k_bucket_sort"],
                v["k_reorder"], v["k_density"], v["k_pressure"], v["k_reduce_pre"], v["k_integrate"],
                v["k_reduce_post"], v["k_compact"], v["k_fill"], v["k_copy"] }'
    fi
    echo "Bytes per particle: everything the world allocated (sph_world_memory_bytes,"
    echo "boundary arrays included) over its particle capacity (1.2 n + 64 in these scenes)."
    if [ -s "$ratios" ]; then
        echo
        echo "Side by side in one process (speedup = first backend's median / the other's):"
        echo
        echo '```'
        cat "$ratios"
        echo '```'
    fi
    if [ -s "$vs" ]; then
        echo
        echo "OpenCL (PoCL, its 2 worker threads) against SIMD on 2 threads at 64k particles, the"
        echo "command of the OpenCL issue, side by side in one process; its target is a speedup"
        echo "simd/opencl of at least 0.5 (OpenCL at most 2x the SIMD time):"
        echo
        echo '```'
        cat "$vs.cmd"
        cat "$vs.ratio"
        echo '```'
        echo
        echo "Their JSON lines (cut after the pass times):"
        echo
        echo '```'
        cat "$vs"
        echo '```'
    fi
    echo
    echo "Commands (from the repository root, after \`make bench\` built it):"
    echo
    echo '```'
    sed -e "s|^|$bin |" -e "s|$bin sph_bench|$bin|" "$cmds"
    echo '```'
    echo
    echo "Raw JSON lines:"
    echo
    echo '```'
    cat "$tmp"
    echo '```'
    echo
    effect_section "$tmp.fx"
    cat "$tmp.fx"
} > "$out"
rm -f "$tmp" "$tmp.one" "$tmp.fx" "$ratios" "$cmds" "$vs" "$vs.cmd" "$vs.one" "$vs.ratio" "$frames_sec"
echo "wrote $out"
