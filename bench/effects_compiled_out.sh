#!/bin/sh
# SPDX-License-Identifier: MIT
# Does a disabled effect cost anything? Builds the library twice without
# OpenCL, once as usual and once with -DSPH_EFFECTS_COMPILED_OUT (no
# surface-tension or adhesion code at all), then runs the pressure-only dam
# break (--effects none) with both benchmark binaries, alternating run by run,
# and prints the median ms/step of each and their ratio per backend.
#   bench/effects_compiled_out.sh [ROUNDS]      (make bench-zero-cost)
set -eu
ROUNDS=${1:-7}
make -s -j2 BUILD=build/cmp-with OPENCL=0 build/cmp-with/sph_bench >/dev/null
make -s -j2 BUILD=build/cmp-without OPENCL=0 CFLAGS=-DSPH_EFFECTS_COMPILED_OUT build/cmp-without/sph_bench >/dev/null
if nm build/cmp-without/libsph.a | grep -q sph_pass_surface_tension; then
    echo "effects_compiled_out.sh: the effects' code is still in the second build" >&2
    exit 1
fi
out=$(mktemp)
i=0
while [ "$i" -lt "$ROUNDS" ]; do
    for b in with without; do
        build/cmp-$b/sph_bench --scene dam2d --n 16384 --backend scalar,simd --effects none \
            --steps 40 --warmup 5 --json | grep '"scene"' | sed "s/^/$b /" >>"$out"
    done
    i=$((i + 1))
done
echo "pressure-only dam2d, 16k particles, median ms/step over $ROUNDS alternating runs (40 steps each)"
echo "| backend | effects compiled in | effects compiled out | in / out |"
echo "|---|---|---|---|"
for be in scalar simd; do
    med() { grep "^$1 " "$out" | grep "\"backend\":\"$be\"" | sed 's/.*"ms_per_step":\([0-9.]*\).*/\1/' | sort -n |
        awk '{a[NR]=$1} END {print (NR % 2) ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2}'; }
    w=$(med with)
    wo=$(med without)
    echo "| $be | $w | $wo | $(echo "$w $wo" | awk '{printf "%.3f", $1/$2}') |"
done
rm -f "$out"
