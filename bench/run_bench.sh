#!/bin/sh
# Runs the standard benchmark set and writes docs/bench.md (make bench).
# Usage: bench/run_bench.sh BUILD_DIR
set -eu
bin="$1/sph_bench"
out=docs/bench.md
tmp=$(mktemp)
run() { echo "\$ sph_bench $*" >&2; "$bin" "$@" --json | grep '"scene"' >> "$tmp"; }
run --scene dam2d --n 16384 --steps 40 --warmup 5
run --scene dam2d --n 65536 --steps 20 --warmup 3
run --scene dam2d --n 262144 --steps 8 --warmup 2
run --scene dam3d --n 16384 --steps 12 --warmup 2
run --scene dam3d --n 65536 --steps 6 --warmup 1
{
    echo "# Benchmarks"
    echo
    echo "Made by \`make bench\` (bench/run_bench.sh): median time of one substep"
    echo "(\`sph_world_step\` with one substep), default def, dam-break scene, viscosity on."
    echo
    echo "- machine: $(lscpu | sed -n 's/^Model name: *//p' | head -1), $(nproc) cores"
    echo "- commit: $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
    echo "- date: $(date -u +%Y-%m-%d)"
    echo
    echo "| scene | dim | particles | backend | isa | threads | neighbours | ms/step | ns/particle/step | sort | density | pressure | viscosity | integrate |"
    echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    sed -e 's/[{}"]//g' "$tmp" | awk -F, '{
        for (i = 1; i <= NF; i++) { split($i, kv, ":"); v[kv[1]] = kv[2] }
        printf "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n",
            v["scene"], v["dim"], v["n"], v["backend"], v["isa"], v["threads"], v["neighbors"],
            v["ms_per_step"], v["ns_per_particle_step"], v["ms_sort"], v["ms_density"],
            v["ms_pressure"], v["ms_viscosity"], v["ms_integrate"] }'
    echo
    echo "Pass columns are mean ms per step. Raw JSON lines:"
    echo
    echo '```'
    cat "$tmp"
    echo '```'
} > "$out"
rm -f "$tmp"
echo "wrote $out"
