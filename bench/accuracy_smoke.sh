#!/bin/sh
# SPDX-License-Identifier: MIT
# The accuracy study's own check (run by make test): a sweep of two settings
# of the dam break must write a well-formed table (header, separator, one row
# per setting, at least one on the Pareto front) and its plot data.
#   bench/accuracy_smoke.sh BUILD_DIR
set -eu
build=${1:-build}
out="$build/accuracy_smoke"
rm -rf "$out" && mkdir -p "$out"
"$build/sph_accuracy" --out "$out" --only dam2d --settings "dx 0.0250|CFL 0.8" --commit smoke >"$out/log"
md="$out/accuracy.md"
fail() { echo "accuracy_smoke: $*"; cat "$md"; exit 1; }
grep -q '^# What accuracy costs in time' "$md" || fail "no title"
grep -q '^## Dam break (2D' "$md" || fail "no dam2d section"
grep -q '^| setting | particles | substeps | ms/substep | run s | error | also |$' "$md" || fail "no table header"
rows=$(grep -c '^| \(\*\*\)\?\(dx 0.0250\|CFL 0.8\)' "$md" || true)
[ "$rows" -eq 2 ] || fail "$rows rows, not 2"
grep -q '^| \*\*' "$md" || fail "no row on the Pareto front"
grep -q '| failed |' "$md" && fail "a setting failed"
[ "$(wc -l <"$out/accuracy_dam2d.dat")" -eq 2 ] || fail "the plot data has not 2 lines"
awk '{ if (NF < 4 || $2 < 0 || $2 > 1) exit 1 }' "$out/accuracy_dam2d.dat" || fail "bad plot data"
# the game-scale study (bench/sph_scale_accuracy.c): the dam at 2k, every
# solver, into a report of its own; its sections go after the study's
scale="$build/accuracy_smoke/scale"
mkdir -p "$scale"
cp "$md" "$scale/accuracy.md"
"$build/sph_scale_accuracy" --smoke --out "$scale" --commit smoke >"$scale/log"
smd="$scale/accuracy.md"
sfail() { echo "accuracy_smoke (game scale): $*"; cat "$smd"; exit 1; }
grep -q '^# What accuracy costs in time' "$smd" || sfail "the study's report was not kept"
grep -q '^## At game scale' "$smd" || sfail "no game-scale section"
grep -q '^\*\*Declared time origin:\*\* .* t = [-+][0-9.]* s' "$smd" || sfail "no declared time shift"
srows=$(grep -c '^| \(PBF (defaults)\|DFSPH\|WCSPH FAST\|WCSPH BALANCED\|WCSPH ACCURATE\) | [0-9]* | [0-9.]* | ' "$smd" || true)
[ "$srows" -eq 5 ] || sfail "$srows solver rows, not 5"
sed -n '/^## At game scale/,$p' "$smd" | grep -q '| failed' && sfail "a solver failed"
# a rerun replaces the sections instead of adding a second copy
"$build/sph_scale_accuracy" --smoke --out "$scale" --commit smoke >"$scale/log"
[ "$(grep -c '^## At game scale' "$smd")" -eq 1 ] || sfail "a rerun added a second copy"
echo "accuracy_smoke: 2 settings, table and plot data well formed; game-scale dam table of 5 solvers"
