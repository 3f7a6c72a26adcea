#!/bin/sh
# SPDX-License-Identifier: MIT
# Every program of the project answers --help and -h with a usage text on
# stdout and exit status 0, and an unknown flag with the usage on stderr and
# exit status 2. Programs that this build did not make (no SDL2, no Box2D)
# are named as skipped. Usage: tests/test_usage.sh BUILD_DIR
set -u
b=${1:-build}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failed=0
tested=0
for p in sph_bench sph_accuracy examples/dam_break examples/game_loop examples/render_osmesa \
    examples/sdl_fluid examples/box2d_splash tests/fuzz_replay; do
    exe=$b/$p
    if [ ! -x "$exe" ]; then
        echo "skipped: $exe (not built)"
        continue
    fi
    for flag in --help -h; do
        "$exe" "$flag" >"$tmp/out" 2>"$tmp/err"
        rc=$?
        if [ $rc -ne 0 ] || ! grep -qi usage "$tmp/out"; then
            echo "FAIL: $p $flag: exit $rc (want 0), stdout:"
            cat "$tmp/out" "$tmp/err"
            failed=$((failed + 1))
        fi
    done
    "$exe" --no-such-flag >"$tmp/out" 2>"$tmp/err"
    rc=$?
    if [ $rc -ne 2 ] || ! grep -qi usage "$tmp/err"; then
        echo "FAIL: $p --no-such-flag: exit $rc (want 2), stderr:"
        cat "$tmp/err"
        failed=$((failed + 1))
    fi
    tested=$((tested + 1))
    echo "ok: $p"
done
echo "test_usage: $tested programs checked, $failed failures"
[ $tested -gt 0 ] && [ $failed -eq 0 ]
