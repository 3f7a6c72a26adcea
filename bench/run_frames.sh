#!/bin/sh
# SPDX-License-Identifier: MIT
# The frame table (make bench-frames): wall ms per 1/60 s frame of the dam
# breaks, per solver, backend and thread count, with the substeps a frame
# takes and what the fluid keeps (density error, depth at the end, lost
# particles), written to docs/bench_frames.md with the commands that made it.
# Usage: bench/run_frames.sh BUILD_DIR
# FRAMES (default 300: 5 s, the impact and the sloshing after it) is the
# frame count of the PBF rows; WCSPH and DFSPH take seconds a frame at 16k,
# so their rows run SLOW_FRAMES (default 30: the first half second) and say
# so. SCENES overrides the scene list ("dam2d:4096 dam2d:16384 ..."); a
# third field sets that scene's PBF frame count (dam2d:65536:60), and a p
# after it (dam3d:65536:20p) runs PBF alone there.
set -eu
bin="$1/sph_bench"
frames="${FRAMES:-300}"
slow="${SLOW_FRAMES:-30}"
scenes="${SCENES:-dam2d:4096 dam2d:16384 dam2d:65536:60 dam3d:16384:60 dam3d:65536:20p}"
out=docs/bench_frames.md
json=$(mktemp)
cmds=$(mktemp)
run() {
    echo "sph_bench $*" >> "$cmds"
    echo "\$ sph_bench $*" >&2
    "$bin" "$@" --json 2>/dev/null | grep '"scene"' >> "$json" || true
}
for sn in $scenes; do
    sc=${sn%%:*}
    rest=${sn#*:}
    n=${rest%%:*}
    f=$frames
    [ "$rest" != "$n" ] && f=${rest#*:}
    pbf_only=0
    case "$f" in *p) pbf_only=1 f=${f%p} ;; esac
    s=$slow
    [ "$f" -lt "$s" ] && s=$f
    # one world a process: alternating with the 1-thread world, the 2-thread
    # 64k dam read 76 ms a frame against 56-58 alone (each evicts the other's
    # arrays from the cache)
    for t in 2 1; do
        run --scene "$sc" --n "$n" --solver pbf --backend simd --threads "$t" --frames "$f"
    done
    [ "$pbf_only" = 1 ] || run --scene "$sc" --n "$n" --solver wcsph,dfsph --backend simd --threads 2 --frames "$s"
done
# OpenCL's PBF beside SIMD's (PoCL on a CPU, a GPU where there is one):
# OPENCL "scene:n:frames ..." (empty: none)
for sn in ${OPENCL-dam2d:65536:60}; do
    sc=${sn%%:*}
    rest=${sn#*:}
    run --scene "$sc" --n "${rest%%:*}" --solver pbf --backend simd,opencl --threads 2 --frames "${rest#*:}"
done
# the frame budget (def.frame_budget_ms): BUDGETS "scene:n:ms,ms ..." (the
# budgets in ms; 8 and 4 where a scene gives none)
for sn in ${BUDGETS:-dam2d:16384 dam2d:65536:8,4,40}; do
    sc=${sn%%:*}
    rest=${sn#*:}
    n=${rest%%:*}
    list=8,4
    [ "$rest" != "$n" ] && list=${rest#*:}
    for ms in $(echo "$list" | tr ',' ' '); do
        run --scene "$sc" --n "$n" --solver pbf --backend simd --threads 2 --frames "${BUDGET_FRAMES:-120}" --budget "$ms"
    done
done
{
    echo "# Frame table"
    echo
    echo "Made by \`make bench-frames\` (bench/run_frames.sh) on $(uname -m), $(grep -m1 'model name' /proc/cpuinfo 2>/dev/null | sed 's/.*: //'), $(nproc) CPUs, $(date -u +%Y-%m-%d)."
    echo "Each row is one world stepping 1/60 s frames with the substeps its solver takes"
    echo "(no cap); each PBF row on SIMD is a process of its own, the runs of the other commands"
    echo "alternate frame by frame in one process (side by side, for their ratios)."
    echo "ms/frame: wall time of one sph_world_step(w, 1/60) (median, p95, max over the frames);"
    echo "density error: the worst particle's compression per frame, median over frames and worst,"
    echo "and the mean compression the solve left (PBF, DFSPH), median over frames;"
    echo "depth: the mean height of the surface at the end against the tank's floor area (in"
    echo "columns 4 spacings wide, the top of the particles reaching up from the floor without a"
    echo "gap of 3 spacings), and in brackets twice the particles' mean height, which a sloshing"
    echo "surface reads as extra depth (settled only after a few seconds: compare them on the"
    echo "300-frame rows; the tank still sloshes at 5 s, +-5 % between 5 and 10 s at 16k, so the"
    echo "surface depth is also given averaged over the last 2.5 s, about a sloshing period, or"
    echo "the second half of a shorter run); budget: def.frame_budget_ms (-: none); lost: removed or"
    echo "outside the tank. LiquidFun's frame on dam2d 16k on this machine class, for reference:"
    echo "9-17 ms at 1 particle iteration (settled depth -85 %), 13-25 ms at 3 (-52 to -79 %);"
    echo "at 64k 29-36 ms (1 iteration)."
    echo
    echo "| scene | n | solver | backend | threads | budget | frames | ms/frame median | p95 | max | substeps/frame | iterations/substep | density error median / worst / mean | depth error at the end / over the last 2.5 s (2 x mean height) | lost |"
    echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    sed -e 's/[{}"]//g' "$json" | awk -F, '{
        for (i = 1; i <= NF; ++i) { split($i, kv, ":"); v[kv[1]] = kv[2] }
        b = "-"; if (v["budget_ms"] + 0 > 0) b = v["budget_ms"] " ms"
        printf "| %s | %s | %s | %s | %s | %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f %% / %.2f %% / %.2f %% | %+.1f %% / %+.1f %% (%+.1f %%) | %s |\n",
            v["scene"], v["n"], v["solver"], v["backend"], v["threads"], b,
            v["frames"], v["ms_per_frame_median"],
            v["ms_per_frame_p95"], v["ms_per_frame_max"], v["substeps_per_frame"], v["iterations_per_substep"],
            100 * v["median_frame_density_error"], 100 * v["max_density_error"], 100 * v["median_frame_mean_density_error"],
            100 * v["settled_depth_error"], 100 * v["depth_error_last_2_5s"], 100 * v["mean_height_depth_error"], v["lost"]
    }'
    echo
    echo "Commands:"
    echo
    sed 's/^/    /' "$cmds"
} > "$out"
rm -f "$json" "$cmds"
echo "wrote $out" >&2
# the same table heads docs/bench.md (its per-substep figures follow it):
# between the frame-table markers, replaced in place, else after the title
bench=docs/bench.md
sec=$(mktemp)
{
    echo "<!-- frame-table:begin (bench/run_frames.sh, \`make bench-frames\`; also in docs/bench_frames.md) -->"
    sed -e '1s/^# Frame table/## Frame table: ms per 1\/60 s frame (the headline)/' "$out"
    echo "<!-- frame-table:end -->"
} > "$sec"
if grep -q '^<!-- frame-table:begin' "$bench" 2>/dev/null; then
    awk -v secfile="$sec" '
        /^<!-- frame-table:begin/ { while ((getline line < secfile) > 0) print line; skip = 1; next }
        /^<!-- frame-table:end/ { skip = 0; next }
        !skip { print }' "$bench" > "$bench.tmp"
elif [ -f "$bench" ]; then
    awk -v secfile="$sec" 'NR == 1 { print; print ""; while ((getline line < secfile) > 0) print line; next } { print }' "$bench" > "$bench.tmp"
else
    { echo "# Benchmarks"; echo; cat "$sec"; } > "$bench.tmp"
fi
mv "$bench.tmp" "$bench"
rm -f "$sec"
echo "wrote the frame table of $bench" >&2
