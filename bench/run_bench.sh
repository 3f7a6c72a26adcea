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
cmds=$(mktemp)
run() {
    echo "sph_bench $* --backend scalar,simd --threads 1,2 --json" >> "$cmds"
    echo "\$ sph_bench $*" >&2
    "$bin" "$@" --backend scalar,simd --threads 1,2 --json >> "$tmp"
}
run --scene dam2d --n 16384 --steps 100 --warmup 10
run --scene dam2d --n 65536 --steps 50 --warmup 5
run --scene dam2d --n 262144 --steps 16 --warmup 2
run --scene dam3d --n 16384 --steps 30 --warmup 3
run --scene dam3d --n 65536 --steps 12 --warmup 2
run --scene dam3d --n 262144 --steps 5 --warmup 1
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
    echo "Pass columns are mean ms per step. Bytes per particle: everything the world"
    echo "allocated (sph_world_memory_bytes, boundary arrays included) over its particle"
    echo "capacity (1.2 n + 64 in these scenes)."
    echo
    echo "Ratios (speedup = median of the first over the second, same process):"
    echo
    echo "| scene | particles | ratio | speedup |"
    echo "|---|---|---|---|"
    awk '/"scene"/ { match($0, /"scene":"[a-z0-9]*"/); sc = substr($0, RSTART + 9, RLENGTH - 10);
                    match($0, /"n":[0-9]*/); n = substr($0, RSTART + 4, RLENGTH - 4) }
         /"ratio"/ { gsub(/[{}"]/, ""); split($0, f, ","); split(f[1], r, ":"); split(f[2], x, ":");
                    printf "| %s | %s | %s | %s |\n", sc, n, r[2], x[2] }' "$tmp"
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
rm -f "$tmp" "$cmds"
echo "wrote $out"
