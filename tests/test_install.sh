#!/bin/sh
# SPDX-License-Identifier: MIT
# Packaging checks (make test-install):
#  1. make install PREFIX=..., then consumers built against the installed copy
#     and run: examples/minimal.c on the shared library (its NEEDED entry is
#     the SONAME libsph.so.0) and on the static one (no libsph.so needed),
#     and tests/install_consumer/box2d_consumer.cpp on the Box2D adapter, each through
#     pkg-config and through CMake find_package(libsph);
#  2. the same from CMake's own install();
#  3. the shared library exports exactly the functions sph.h declares;
#  4. the library builds with a plain cc command line from sources.mk.
# Usage: tests/test_install.sh BUILD_DIR [BOX2D (1|0)]
set -eu
build=${1:-build}
box2d=${2:-1}
top=$(pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
pass=0
fail=0
check() { if "$@"; then pass=$((pass + 1)); else echo "FAILED: $*"; fail=$((fail + 1)); fi; }

needs() { # binary: the libsph entry of its NEEDED list, or "none"
    readelf -d "$1" | sed -n 's/.*NEEDED.*\[\(libsph[^]]*\)\].*/\1/p' | grep . || echo none
}
# run BINARY PREFIX EXPECTED_NEEDED [ARGS]: libsph link as expected, runs and exits 0
run() {
    bin=$1 prefix=$2 want=$3
    shift 3
    got=$(needs "$bin")
    if [ "$got" != "$want" ]; then echo "$bin: links $got, expected $want"; return 1; fi
    LD_LIBRARY_PATH="$prefix/lib" "$bin" "$@" > "$tmp/run.log" 2>&1 || { cat "$tmp/run.log"; return 1; }
}

pc_shared() {
    PKG_CONFIG_PATH="$1/lib/pkgconfig" cc -std=c99 examples/minimal.c \
        $(PKG_CONFIG_PATH="$1/lib/pkgconfig" pkg-config --cflags --libs libsph) -o "$tmp/pc_shared" &&
        run "$tmp/pc_shared" "$1" libsph.so.0
}
pc_static() { # -l:libsph.a picks the archive over the .so that -lsph would find
    libs=$(PKG_CONFIG_PATH="$1/lib/pkgconfig" pkg-config --static --libs libsph | sed 's/-lsph\( \|$\)/-l:libsph.a /')
    cc -std=c99 examples/minimal.c $(PKG_CONFIG_PATH="$1/lib/pkgconfig" pkg-config --cflags libsph) $libs \
        -o "$tmp/pc_static" &&
        run "$tmp/pc_static" "$1" none
}
pc_box2d() {
    PKG_CONFIG_PATH="$1/lib/pkgconfig" c++ -std=c++14 tests/install_consumer/box2d_consumer.cpp \
        $(PKG_CONFIG_PATH="$1/lib/pkgconfig" pkg-config --cflags --libs libsph-box2d) -o "$tmp/pc_box2d" &&
        run "$tmp/pc_box2d" "$1" libsph.so.0
}
cmake_consumer() { # prefix label
    cmake -S tests/install_consumer -B "$tmp/consumer_$2" -DCMAKE_PREFIX_PATH="$1" \
        -DSPH_EXAMPLES_DIR="$top/examples" -DSPH_CONSUMER_BOX2D="$box2d" > "$tmp/cmake.log" 2>&1 &&
        cmake --build "$tmp/consumer_$2" > "$tmp/cmake.log" 2>&1 || { cat "$tmp/cmake.log"; return 1; }
    run "$tmp/consumer_$2/minimal_shared" "$1" libsph.so.0 &&
        run "$tmp/consumer_$2/minimal_static" "$1" none &&
        if [ "$box2d" = 1 ]; then run "$tmp/consumer_$2/box2d_consumer" "$1" libsph.so.0; fi
}
soname() { # prefix: libsph.so -> libsph.so.0 -> libsph.so.0.x.y, SONAME libsph.so.0
    [ "$(readlink "$1/lib/libsph.so")" = libsph.so.0 ] &&
        readlink "$1/lib/libsph.so.0" | grep -q '^libsph\.so\.0\.[0-9]*\.[0-9]*$' &&
        readelf -d "$1/lib/libsph.so.0" | grep -q 'SONAME.*\[libsph\.so\.0\]'
}
consume() { # prefix label
    echo "== $2 install: $1"
    check soname "$1"
    check pc_shared "$1"
    check pc_static "$1"
    if [ "$box2d" = 1 ]; then check pc_box2d "$1"; fi
    check cmake_consumer "$1" "$2"
}

make -s install PREFIX="$tmp/make_prefix" BUILD="$build" > /dev/null
consume "$tmp/make_prefix" make
cmake -S . -B "$tmp/cmake_build" -DSPH_BUILD_TESTS=OFF -DSPH_BUILD_EXAMPLES=OFF > /dev/null
cmake --build "$tmp/cmake_build" -j2 > /dev/null
cmake --install "$tmp/cmake_build" --prefix "$tmp/cmake_prefix" > /dev/null
consume "$tmp/cmake_prefix" cmake
# CMake without a build type builds Release (-O3 in its flags)
check grep -q '^CMAKE_BUILD_TYPE:STRING=Release$' "$tmp/cmake_build/CMakeCache.txt"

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
