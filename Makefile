# libsph: plain Makefile, no configuration step. Sources come from sources.mk,
# which CMakeLists.txt reads too, so the two builds cannot drift.
#   make                 build/libsph.a and build/libsph.so
#   make test            build and run the cmocka tests
#   make SANITIZE=1 test the same under AddressSanitizer + UBSan
#   make demo            install missing Debian packages, render the dam break with
#                        OSMesa to out/frames/frame_NNNN.png and out/demo.gif
#   make bench           speed benchmark, writes docs/bench.md
#   make SIMD=avx2       instruction set of the SIMD backend: sse2 (default on
#                        x86-64: runs on any x86-64), avx2, avx512, neon (AArch64),
#                        native (-march=native, the widest this CPU has) or none
#                        (portable C fallback). Use a BUILD dir per choice.
include sources.mk

CC ?= cc
ifeq ($(origin CC),default)
CC = cc
endif
BUILD ?= build
ifeq ($(SANITIZE),1)
BUILD := $(BUILD)/sanitize
SAN_FLAGS = -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
endif
OPT ?= -O2

# The SIMD backend's instruction set; its flags go to SPH_SIMD_SOURCES only.
ARCH := $(shell uname -m)
ifeq ($(ARCH),x86_64)
SIMD ?= sse2
else ifeq ($(ARCH),aarch64)
SIMD ?= neon
else
SIMD ?= none
endif
SIMD_FLAGS_sse2 = -DSPH_SIMD_SSE2
SIMD_FLAGS_avx2 = -mavx2 -mfma -DSPH_SIMD_AVX2
SIMD_FLAGS_avx512 = -mavx512f -mavx512vl -mavx512dq -mavx2 -mfma -DSPH_SIMD_AVX512
SIMD_FLAGS_neon = -DSPH_SIMD_NEON
SIMD_FLAGS_native = -march=native
SIMD_FLAGS_none = -DSPH_SIMD_NONE
ifeq ($(origin SIMD_FLAGS_$(SIMD)),undefined)
$(error SIMD=$(SIMD): choose sse2, avx2, avx512, neon, native or none)
endif
# -O3 for the SIMD files only: the pressure and viscosity passes measured
# 1.4-1.6x faster than at -O2 (2D dam break, 64k, AVX-512, side by side).
SIMD_OPT ?= -O3
SIMD_FLAGS = $(SIMD_OPT) $(SIMD_FLAGS_$(SIMD))

WARN = -Wall -Wextra -Werror
# -ffp-contract=off: no fused multiply-add behind our back, so paths can agree bitwise.
LIB_CFLAGS = -std=c99 -pedantic $(WARN) $(OPT) -g -ffp-contract=off -fPIC -fvisibility=hidden \
	-DSPH_BUILD_SHARED -Iinclude -Isrc $(SAN_FLAGS) $(CFLAGS)
APP_CFLAGS = -std=c99 $(WARN) $(OPT) -g -ffp-contract=off -Iinclude -Isrc $(SAN_FLAGS) $(CFLAGS)
LDLIBS_LIB = -lm -pthread

CMOCKA_CFLAGS := $(shell pkg-config --cflags cmocka 2>/dev/null)
CMOCKA_LIBS := $(shell pkg-config --libs cmocka 2>/dev/null || echo -lcmocka)
# the renderer (examples/render_osmesa.c) and its test need OSMesa and libpng
RENDER_CFLAGS = $(shell pkg-config --cflags osmesa libpng 2>/dev/null)
RENDER_LIBS = $(shell pkg-config --libs osmesa libpng 2>/dev/null || echo -lOSMesa -lpng)
PNG_CFLAGS = $(shell pkg-config --cflags libpng 2>/dev/null)
PNG_LIBS = $(shell pkg-config --libs libpng 2>/dev/null || echo -lpng)

OBJS = $(SPH_SOURCES:src/%.c=$(BUILD)/obj/%.o)
SIMD_OBJS = $(SPH_SIMD_SOURCES:src/%.c=$(BUILD)/obj/%.o)
DEPS = $(OBJS:.o=.d)
TEST_BINS = $(SPH_TESTS:%=$(BUILD)/tests/%)
EXAMPLE_BINS = $(SPH_EXAMPLES:%=$(BUILD)/examples/%)

# Debian packages each target needs (installed by `make deps` when missing).
DEPS_BUILD = build-essential pkg-config
DEPS_TEST = libcmocka-dev libosmesa6-dev libpng-dev
# gifsicle assembles and optimises the animation, but it reads only GIF, so
# ImageMagick's convert turns each PNG frame into a GIF first: both are plain
# Debian packages (ffmpeg would do it in one go but pulls in far more), and
# no GIF or palette code of our own is needed.
DEPS_DEMO = libosmesa6-dev libpng-dev gifsicle imagemagick

.PHONY: all lib test examples demo deps deps-test deps-demo clean bench
all: lib
lib: $(BUILD)/libsph.a $(BUILD)/libsph.so

$(SIMD_OBJS): EXTRA_CFLAGS = $(SIMD_FLAGS)
# the ISA is recorded so that changing SIMD in the same BUILD dir rebuilds
$(BUILD)/simd_isa.$(SIMD):
	@mkdir -p $(BUILD) && rm -f $(BUILD)/simd_isa.* && touch $@
$(SIMD_OBJS): $(BUILD)/simd_isa.$(SIMD)

$(BUILD)/obj/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(LIB_CFLAGS) $(EXTRA_CFLAGS) -MMD -MP -c $< -o $@

$(BUILD)/libsph.a: $(OBJS)
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/libsph.so: $(OBJS)
	$(CC) -shared $(SAN_FLAGS) -o $@ $^ $(LDLIBS_LIB)

$(BUILD)/tests/%: tests/%.c tests/test_util.h $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $(CMOCKA_CFLAGS) $< -o $@ $(BUILD)/libsph.a $(CMOCKA_LIBS) $(LDLIBS_LIB)

$(BUILD)/examples/%: examples/%.c $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $< -o $@ $(BUILD)/libsph.a $(LDLIBS_LIB)

# Own rules: these two link OSMesa and libpng, which the library does not need.
$(BUILD)/examples/render_osmesa: examples/render_osmesa.c include/sph.h $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $(RENDER_CFLAGS) $< -o $@ $(BUILD)/libsph.a $(RENDER_LIBS) $(LDLIBS_LIB)

$(BUILD)/tests/test_render: tests/test_render.c tests/test_util.h $(BUILD)/libsph.a $(BUILD)/examples/render_osmesa
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $(CMOCKA_CFLAGS) $(PNG_CFLAGS) -DRENDER_BIN='"$(BUILD)/examples/render_osmesa"' \
	  $< -o $@ $(BUILD)/libsph.a $(CMOCKA_LIBS) $(PNG_LIBS) $(LDLIBS_LIB)

examples: $(EXAMPLE_BINS) $(BUILD)/examples/render_osmesa

# Runs every test program; each prints cmocka's summary. Fails if any fails.
test: deps-test $(TEST_BINS) $(BUILD)/examples/minimal
	@fail=0; for t in $(TEST_BINS); do \
	  echo "== $$t"; $$t || fail=1; done; \
	echo "== header as C++"; \
	  printf '#include "sph.h"\nint main(void){return sph_version()==SPH_VERSION?0:1;}\n' > $(BUILD)/cxx_check.cpp && \
	  $${CXX:-c++} -Wall -Wextra -Werror -Iinclude -fsyntax-only $(BUILD)/cxx_check.cpp || fail=1; \
	echo "== examples/minimal"; $(BUILD)/examples/minimal > /dev/null || fail=1; \
	if [ $$fail -ne 0 ]; then echo "make test: FAILED"; exit 1; fi; echo "make test: all passed"

# Renders the default scene (2D dam break, 640x360, 90 frames) and makes the
# animation. DEMO_ARGS adds flags for render_osmesa, e.g.
#   make demo DEMO_ARGS="--width 128 --height 128 --frames 10"
DEMO_ARGS ?=
DEMO_OUT = out
demo: deps-demo $(BUILD)/examples/render_osmesa
	@rm -rf $(DEMO_OUT)/frames $(DEMO_OUT)/gif $(DEMO_OUT)/demo.gif
	$(BUILD)/examples/render_osmesa --out $(DEMO_OUT)/frames $(DEMO_ARGS)
	@echo "demo: converting frames to GIF (ImageMagick) and assembling $(DEMO_OUT)/demo.gif (gifsicle)"
	@mkdir -p $(DEMO_OUT)/gif
	@for f in $(DEMO_OUT)/frames/frame_*.png; do \
	  convert "$$f" "$(DEMO_OUT)/gif/$$(basename "$$f" .png).gif" || exit 1; done
	@gifsicle --delay 3 --loopcount=forever -O2 --colors 256 $(DEMO_OUT)/gif/frame_*.gif -o $(DEMO_OUT)/demo.gif
	@rm -rf $(DEMO_OUT)/gif
	@echo "demo: wrote $(DEMO_OUT)/frames/frame_NNNN.png and $(DEMO_OUT)/demo.gif ($$(du -k $(DEMO_OUT)/demo.gif | cut -f1) KB)"

$(BUILD)/sph_bench: bench/sph_bench.c $(BUILD)/libsph.a
	$(CC) $(APP_CFLAGS) $< -o $@ $(BUILD)/libsph.a $(LDLIBS_LIB)

# Runs the standard benchmark set and writes docs/bench.md. The figures are
# for this machine, so the SIMD files are built with -march=native (AVX-512
# here) in their own BUILD dir; BENCH_SIMD=sse2 etc. measures another choice.
BENCH_SIMD ?= native
bench:
	$(MAKE) BUILD=build/bench-$(BENCH_SIMD) SIMD=$(BENCH_SIMD) build/bench-$(BENCH_SIMD)/sph_bench
	./bench/run_bench.sh build/bench-$(BENCH_SIMD) $(BENCH_SIMD)

# Installs missing Debian packages when run as root; otherwise says what is missing.
deps:
	@./.ci/install-deps $(DEPS_BUILD) $(DEPS_TEST)
deps-test:
	@./.ci/install-deps $(DEPS_BUILD) $(DEPS_TEST)
deps-demo:
	@./.ci/install-deps $(DEPS_BUILD) $(DEPS_DEMO)

clean:
	rm -rf $(BUILD)

-include $(DEPS)
