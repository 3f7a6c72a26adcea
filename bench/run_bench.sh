#!/bin/sh
# Runs the standard benchmark set and writes docs/bench.md (make bench).
# Usage: bench/run_bench.sh BUILD_DIR SIMD_CHOICE
# Every line runs scalar, SIMD on 1 thread and SIMD on 2 threads side by side
# in one process (alternating step by step), so ratios survive a noisy machine.
set -eu
bin="$1/sph_bench"
simd="${2:-unknown}"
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
run --scene dam2d --n 16384 --steps 60 --warmup 10
run --scene dam2d --n 65536 --steps 30 --warmup 5
run --scene dam2d --n 262144 --steps 10 --warmup 2
run --scene dam3d --n 16384 --steps 20 --warmup 3
run --scene dam3d --n 65536 --steps 8 --warmup 2
run --scene dam3d --n 262144 --steps 4 --warmup 1
{
    echo "# Benchmarks"
    echo
    echo "Made by \`make bench\` (bench/run_bench.sh): median wall time of one substep"
    echo "(\`sph_world_step\` with one substep), default def (Wendland C2, h = 2.1 dx),"
    echo "dam-break scene, pressure + viscosity. Each line of the list below ran scalar,"
    echo "SIMD on 1 thread and SIMD on 2 threads (the built-in pool) in one process,"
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
    echo "Pass columns are mean ms per step (on OpenCL: device time from profiling events;"
    echo "the viscosity sum runs inside the pressure kernel there, so its time is in pressure)."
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
} > "$out"
rm -f "$tmp" "$tmp.one" "$ratios" "$cmds"
echo "wrote $out"
