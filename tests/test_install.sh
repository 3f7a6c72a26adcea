#!/bin/sh
# SPDX-License-Identifier: MIT
# Packaging checks (make test-install):
#  1. make install PREFIX=... then examples/minimal.c built through pkg-config
#     and through CMake find_package(libsph) against the installed copy;
#  2. the same from CMake's own install();
#  3. the shared library exports exactly the functions sph.h declares;
#  4. the library builds with a plain cc command line from sources.mk.
set -eu
build=${1:-build}
top=$(pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pass=0
fail=0
check() { if "$@"; then pass=$((pass + 1)); else echo "FAILED: $*"; fail=$((fail + 1)); fi; }

consume() { # prefix label
    prefix=$1
    PKG_CONFIG_PATH="$prefix/lib/pkgconfig" cc -std=c99 -Wall -Wextra -Werror examples/minimal.c \
        $(PKG_CONFIG_PATH="$prefix/lib/pkgconfig" pkg-config --cflags --libs libsph) -o "$tmp/min_pc" &&
        LD_LIBRARY_PATH="$prefix/lib" "$tmp/min_pc" > /dev/null &&
        cmake -S tests/install_consumer -B "$tmp/consumer_$2" -DCMAKE_PREFIX_PATH="$prefix" \
            -DSPH_MINIMAL_SOURCE="$top/examples/minimal.c" > /dev/null &&
        cmake --build "$tmp/consumer_$2" > /dev/null &&
        LD_LIBRARY_PATH="$prefix/lib" "$tmp/consumer_$2/minimal_installed" > /dev/null
}

make -s install PREFIX="$tmp/make_prefix" BUILD="$build" > /dev/null
check consume "$tmp/make_prefix" make
cmake -S . -B "$tmp/cmake_build" -DSPH_BUILD_TESTS=OFF -DSPH_BUILD_EXAMPLES=OFF > /dev/null
cmake --build "$tmp/cmake_build" -j2 > /dev/null
cmake --install "$tmp/cmake_build" --prefix "$tmp/cmake_prefix" > /dev/null
check consume "$tmp/cmake_prefix" cmake

# exported symbols == SPH_API declarations (the Box2D adapter's are in its
# own library, libsph_box2d.a, not in libsph.so)
nm -D --defined-only "$build/libsph.so" | awk '$2 == "T" {print $3}' | sort > "$tmp/exported"
grep -h '^SPH_API ' $(ls include/*.h | grep -v sph_box2d.h) | grep -o '[a-z_0-9]*(' | head -n 1000 | sed 's/($//' |
    grep '^sph_' | sort -u > "$tmp/declared"
if cmp -s "$tmp/exported" "$tmp/declared"; then pass=$((pass + 1)); else
    echo "FAILED: exported symbols differ from the SPH_API declarations:"; diff "$tmp/exported" "$tmp/declared" || true
    fail=$((fail + 1)); fi

# plain cc from the documented source list
srcs=$(sed -n '/^SPH_SOURCES/,/^$/p' sources.mk | grep -o 'src/[a-z_]*\.c')
check cc -std=c99 -O2 -Iinclude -Isrc $srcs examples/minimal.c -lm -o "$tmp/min_plain"
check "$tmp/min_plain" > /dev/null

echo "test-install: $pass passed, $fail failed"
[ "$fail" -eq 0 ]
