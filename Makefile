# SPDX-License-Identifier: MIT
# libsph: plain Makefile, no configuration step. Sources come from sources.mk,
# which CMakeLists.txt reads too, so the two builds cannot drift.
#   make                 build/libsph.a and build/libsph.so (-> libsph.so.0 -> libsph.so.0.x.y)
#   make test            build and run the cmocka tests (quiet: logs in build/test-logs)
#   make check           the fast subset of make test, under a minute
#   make SANITIZE=1 test the same under AddressSanitizer + UBSan
#   make OPENCL=0        leave the OpenCL backend out (no -lOpenCL)
#   make BOX2D=0         leave the Box2D adapter (build/libsph_box2d.a, C++) out
#   make demo            install missing Debian packages, render the dam break (surface
#                        style, OSMesa) to out/frames/frame_NNNN.png, a crates splash to
#                        out/frames_splash, the 3D dam to out/frames_3d, all into out/demo.gif
#   make bench           speed benchmark, writes docs/bench.md
#   make bench-effects   only its effect cost section (the rest of docs/bench.md is kept)
#   make bench-frames    the frame table (ms per 1/60 s frame per solver), docs/bench_frames.md
#   make test-windows    mingw-w64 cross build, core tests and a DLL consumer under wine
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
# The shared library is versioned: libsph.so -> libsph.so.0 (the SONAME) ->
# libsph.so.0.x.y, the version CMakeLists.txt's project() names.
SPH_VERSION_STR := $(shell sed -n 's/^project.libsph VERSION \([0-9.]*\).*/\1/p' CMakeLists.txt)
SPH_SOVERSION := $(firstword $(subst ., ,$(SPH_VERSION_STR)))
SPH_SONAME = libsph.so.$(SPH_SOVERSION)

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
# SIMD_DISPATCH=1 (the default with SIMD=sse2): the SIMD files are built a
# second time for AVX2 + FMA and the library takes that copy at run time
# where the CPU has both (sph_simd.h), so a baseline x86-64 build still runs
# 8 lanes on the CPUs that have them. SIMD_DISPATCH=0: the baseline alone.
SIMD_DISPATCH ?= $(if $(filter sse2,$(SIMD)),1,0)
SIMD_AVX2_FLAGS = $(SIMD_OPT) $(SIMD_FLAGS_avx2) -DSPH_SIMD_VARIANT_AVX2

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

# The OpenCL backend, on by default: ocl-icd's loader and headers, PoCL to run
# it on the CPU. OPENCL=0 builds without it (SPH_BACKEND_OPENCL is then
# SPH_ERR_BACKEND_UNAVAILABLE).
OPENCL ?= 1
ifeq ($(OPENCL),1)
CL_DEFS = -DSPH_HAVE_OPENCL=1 -DCL_TARGET_OPENCL_VERSION=120
LIB_CFLAGS += $(CL_DEFS)
APP_CFLAGS += $(CL_DEFS)
LDLIBS_LIB += -lOpenCL
OPENCL_HEADER = include/sph_opencl.h
LIB_SOURCES = $(SPH_SOURCES) $(SPH_OPENCL_SOURCES)
CL_EMBED_OBJ = $(BUILD)/obj/sph_cl_embed.o
DEPS_OPENCL = ocl-icd-opencl-dev opencl-headers pocl-opencl-icd clinfo
CXX_CL_INCLUDE = \#include "sph_opencl.h"\n
else
LIB_SOURCES = $(SPH_SOURCES)
CL_EMBED_OBJ =
DEPS_OPENCL =
endif

# The Box2D adapter (src/sph_box2d.cpp, the one C++ file): a library of its
# own, libsph_box2d.a, so C users of libsph need no C++ runtime. On by
# default (Debian's libbox2d-dev, installed by the deps targets); BOX2D=0
# leaves it out.
BOX2D ?= 1
CXX ?= c++
ifeq ($(origin CXX),default)
CXX = c++
endif
ifeq ($(BOX2D),1)
BOX2D_CFLAGS = $(shell pkg-config --cflags box2d 2>/dev/null)
BOX2D_LIBS = $(shell pkg-config --libs box2d 2>/dev/null || echo -lbox2d)
BOX2D_LIB = $(BUILD)/libsph_box2d.a
BOX2D_BINS = $(BUILD)/tests/test_box2d
BOX2D_EXAMPLES = $(BUILD)/examples/box2d_splash
DEPS_BOX2D = libbox2d-dev
endif
CXX_FLAGS = -std=c++14 $(WARN) $(OPT) -g -Iinclude $(BOX2D_CFLAGS) $(SAN_FLAGS) $(CXXFLAGS)

OBJS = $(LIB_SOURCES:src/%.c=$(BUILD)/obj/%.o) $(CL_EMBED_OBJ)
SIMD_OBJS = $(SPH_SIMD_SOURCES:src/%.c=$(BUILD)/obj/%.o)
ifeq ($(SIMD_DISPATCH),1)
SIMD_AVX2_OBJS = $(SPH_SIMD_SOURCES:src/%.c=$(BUILD)/obj/avx2/%.o)
OBJS += $(SIMD_AVX2_OBJS)
LIB_CFLAGS += -DSPH_SIMD_DISPATCH_AVX2
endif
DEPS = $(OBJS:.o=.d)
TEST_BINS = $(SPH_TESTS:%=$(BUILD)/tests/%)
EXAMPLE_BINS = $(SPH_EXAMPLES:%=$(BUILD)/examples/%)

# Debian packages each target needs (installed by `make deps` when missing).
DEPS_BUILD = build-essential pkg-config $(DEPS_OPENCL) $(DEPS_BOX2D)
DEPS_TEST = libcmocka-dev libosmesa6-dev libpng-dev
# gifsicle assembles and optimises the animation, but it reads only GIF, so
# ImageMagick's convert turns each PNG frame into a GIF first: both are plain
# Debian packages (ffmpeg would do it in one go but pulls in far more), and
# no GIF or palette code of our own is needed.
DEPS_DEMO = libosmesa6-dev libpng-dev gifsicle imagemagick

.PHONY: all lib test check examples demo deps deps-test deps-demo clean bench bench-effects bench-frames
.PHONY: bench-zero-cost test-soak fuzz fuzz-replay valgrind install test-install lint accuracy test-arm64 format format-check docs
all: lib
lib: $(BUILD)/libsph.a $(BUILD)/libsph.so $(BOX2D_LIB)

$(SIMD_OBJS): EXTRA_CFLAGS = $(SIMD_FLAGS)
# the ISA is recorded so that changing SIMD in the same BUILD dir rebuilds
$(BUILD)/simd_isa.$(SIMD):
	@mkdir -p $(BUILD) && rm -f $(BUILD)/simd_isa.* && touch $@
$(SIMD_OBJS): $(BUILD)/simd_isa.$(SIMD)

$(BUILD)/obj/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(LIB_CFLAGS) $(EXTRA_CFLAGS) -MMD -MP -c $< -o $@

$(BUILD)/obj/avx2/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(LIB_CFLAGS) $(SIMD_AVX2_FLAGS) -MMD -MP -c $< -o $@

# The kernels, embedded as C strings by the one script CMake runs too.
$(BUILD)/gen/sph_cl_embed.c: cl/embed.sh src/sph_formulas.h $(SPH_CL_SOURCES)
	@mkdir -p $(dir $@)
	sh cl/embed.sh $@ src/sph_formulas.h $(SPH_CL_SOURCES)

$(BUILD)/obj/sph_cl_embed.o: $(BUILD)/gen/sph_cl_embed.c
	@mkdir -p $(dir $@)
	$(CC) $(LIB_CFLAGS) -c $< -o $@

$(BUILD)/libsph.a: $(OBJS)
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/libsph.so.$(SPH_VERSION_STR): $(OBJS)
	$(CC) -shared -Wl,-soname,$(SPH_SONAME) $(SAN_FLAGS) -o $@ $^ $(LDLIBS_LIB)

$(BUILD)/libsph.so: $(BUILD)/libsph.so.$(SPH_VERSION_STR)
	ln -sf libsph.so.$(SPH_VERSION_STR) $(BUILD)/$(SPH_SONAME)
	ln -sf $(SPH_SONAME) $@

$(BUILD)/obj/sph_box2d.o: src/sph_box2d.cpp include/sph_box2d.h include/sph.h
	@mkdir -p $(dir $@)
	$(CXX) $(CXX_FLAGS) -fPIC -fvisibility=hidden -DSPH_BUILD_SHARED -c $< -o $@

$(BUILD)/libsph_box2d.a: $(BUILD)/obj/sph_box2d.o
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/tests/test_box2d: tests/test_box2d.cpp $(BUILD)/libsph_box2d.a $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CXX) $(CXX_FLAGS) $(CMOCKA_CFLAGS) $< -o $@ $(BUILD)/libsph_box2d.a $(BUILD)/libsph.a $(BOX2D_LIBS) \
	  $(CMOCKA_LIBS) $(LDLIBS_LIB)

$(BUILD)/examples/box2d_splash: examples/box2d_splash.cpp $(BUILD)/libsph_box2d.a $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CXX) $(CXX_FLAGS) $< -o $@ $(BUILD)/libsph_box2d.a $(BUILD)/libsph.a $(BOX2D_LIBS) $(LDLIBS_LIB)

$(BUILD)/tests/%: tests/%.c tests/test_util.h tests/test_poison.h $(wildcard bench/*.h) $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $(CMOCKA_CFLAGS) $< -o $@ $(BUILD)/libsph.a $(CMOCKA_LIBS) $(LDLIBS_LIB)

$(BUILD)/examples/%: examples/%.c $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $< -o $@ $(BUILD)/libsph.a $(LDLIBS_LIB)

# Own rules: these two link OSMesa and libpng, which the library does not need.
# The surface style (examples/render_surface.c) is GLSL through libOSMesa's
# own GL entry points.
$(BUILD)/examples/render_osmesa: examples/render_osmesa.c examples/render_surface.c examples/render_surface.h examples/crate2d.h examples/cli_args.h \
	  examples/font5x7.h include/sph.h $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $(RENDER_CFLAGS) $< examples/render_surface.c -o $@ $(BUILD)/libsph.a $(RENDER_LIBS) \
	  $(LDLIBS_LIB)

$(BUILD)/tests/test_render: tests/test_render.c tests/test_util.h $(BUILD)/libsph.a $(BUILD)/examples/render_osmesa
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $(CMOCKA_CFLAGS) $(PNG_CFLAGS) -DRENDER_BIN='"$(BUILD)/examples/render_osmesa"' \
	  $< -o $@ $(BUILD)/libsph.a $(CMOCKA_LIBS) $(PNG_LIBS) $(LDLIBS_LIB)

# The real-time windowed sample (examples/sdl_fluid.c): SDL2 (Debian's
# libsdl2-dev) and OpenGL, built only where pkg-config finds SDL2; its test
# (tests/test_render_sdl.c) runs it under Xvfb (xvfb-run, Debian's xvfb) and
# skips itself where xvfb-run is missing.
SDL2 ?= $(shell pkg-config --exists sdl2 2>/dev/null && echo 1 || echo 0)
ifeq ($(SDL2),1)
SDL_CFLAGS = $(shell pkg-config --cflags sdl2 2>/dev/null)
SDL_LIBS = $(shell pkg-config --libs sdl2 gl 2>/dev/null || echo -lSDL2 -lGL)
SDL_EXAMPLES = $(BUILD)/examples/sdl_fluid
SDL_TESTS = $(BUILD)/tests/test_render_sdl
endif

$(BUILD)/examples/sdl_fluid: examples/sdl_fluid.c examples/render_surface.c examples/render_surface.h \
	  examples/crate2d.h examples/cli_args.h examples/font5x7.h include/sph.h $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $(SDL_CFLAGS) $(PNG_CFLAGS) $< examples/render_surface.c -o $@ $(BUILD)/libsph.a \
	  $(SDL_LIBS) $(PNG_LIBS) $(LDLIBS_LIB)

$(BUILD)/tests/test_render_sdl: tests/test_render_sdl.c tests/test_util.h $(BUILD)/libsph.a $(BUILD)/examples/sdl_fluid
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) $(CMOCKA_CFLAGS) $(PNG_CFLAGS) -DSDL_FLUID_BIN='"$(BUILD)/examples/sdl_fluid"' \
	  $< -o $@ $(BUILD)/libsph.a $(CMOCKA_LIBS) $(PNG_LIBS) $(LDLIBS_LIB)

examples: $(EXAMPLE_BINS) $(BUILD)/examples/render_osmesa $(BOX2D_EXAMPLES) $(SDL_EXAMPLES)
	@if [ "$(SDL2)" != 1 ]; then echo "examples: sdl_fluid skipped: SDL2 not found by pkg-config, or SDL2=0" \
	  "(Debian: apt-get install libsdl2-dev)"; fi

# Runs every test program through tests/run_tests.sh: one line per job as it
# ends, ([k/N] name (s)), each job's output in $(BUILD)/test-logs/<name>.log,
# printed only for a job that failed, and one line at the end, "N passed,
# N failed". Fails if any fails.
# For the extra CI passes (sanitizers, clang) that need not repeat the long
# physics: SKIP_TESTS="test_a test_b" leaves programs out (said, not hidden),
# TEST_EXTRA=0 leaves out the re-runs on other backends and solvers.
SKIP_TESTS ?=
TEST_EXTRA ?= 1
# Test jobs run this many at a time (tests/run_tests.sh), the longest first
# (TESTS_LONG_FIRST, in the order of SPH_TESTS), so the last job to end is short.
TEST_JOBS ?= $(shell nproc 2>/dev/null || echo 1)
TEST_LOGS = $(BUILD)/test-logs
TESTS_LONG_FIRST = test_bodies test_opencl test_solver test_hydrostatic test_viscous_flows test_surface_tension \
	test_stability test_periodic test_dam_break
RUN_TESTS = $(filter-out $(SKIP_TESTS:%=$(BUILD)/tests/%),$(TEST_BINS) $(BOX2D_BINS) $(SDL_TESTS))
# the public headers compile as C++ (the job list's first job)
$(BUILD)/cxx_check.cpp: include/sph.h $(OPENCL_HEADER) Makefile
	@mkdir -p $(BUILD)
	@printf '#include "sph.h"\n$(CXX_CL_INCLUDE)int main(void){return sph_version()==SPH_VERSION?0:1;}\n' > $@
CXX_CHECK_JOB = echo "headers_as_cxx $(CXX) -Wall -Wextra -Werror -Iinclude -fsyntax-only $(BUILD)/cxx_check.cpp"
test: deps-test $(TEST_BINS) $(BOX2D_BINS) $(SDL_TESTS) $(BOX2D_EXAMPLES) $(BUILD)/examples/minimal $(BUILD)/examples/game_loop \
	  $(BUILD)/tests/fuzz_replay $(BUILD)/sph_accuracy $(BUILD)/sph_scale_accuracy $(BUILD)/sph_bench $(BUILD)/examples/dam_break \
	  $(BUILD)/cxx_check.cpp
	@if [ -n "$(strip $(SKIP_TESTS))" ]; then echo "== left out by SKIP_TESTS: $(SKIP_TESTS)"; fi; \
	if [ "$(TEST_EXTRA)" != 1 ]; then echo "== TEST_EXTRA=0: the re-runs on other backends and solvers are left out"; fi; \
	echo "== running the test jobs, $(TEST_JOBS) at a time (tests/run_tests.sh; logs in $(TEST_LOGS))"; \
	{ $(CXX_CHECK_JOB); \
	  if [ "$(TEST_EXTRA)" = 1 ]; then echo "stability_suite_with_dfsph SPH_TEST_SOLVER=dfsph $(BUILD)/tests/test_stability"; \
	    echo "stability_suite_with_pbf SPH_TEST_SOLVER=pbf $(BUILD)/tests/test_stability"; \
	    echo "stability_suite_on_simd_with_pbf SPH_TEST_BACKEND=simd SPH_TEST_SOLVER=pbf $(BUILD)/tests/test_stability"; \
	    echo "stability_suite_on_simd_with_dfsph SPH_TEST_BACKEND=simd SPH_TEST_SOLVER=dfsph $(BUILD)/tests/test_stability"; fi; \
	  if [ "$(TEST_EXTRA)$(OPENCL)" = 11 ]; then \
	    echo "stability_suite_on_opencl_with_dfsph SPH_TEST_BACKEND=opencl SPH_TEST_SOLVER=dfsph $(BUILD)/tests/test_stability"; \
	    echo "stability_suite_on_opencl_with_pbf SPH_TEST_BACKEND=opencl SPH_TEST_SOLVER=pbf $(BUILD)/tests/test_stability"; \
	    echo "test_pbf_on_opencl SPH_TEST_BACKEND=opencl $(BUILD)/tests/test_pbf"; \
	    echo "test_bodies_dfsph_cases_on_opencl SPH_TEST_BACKEND=opencl SPH_TEST_FILTER='test_dfsph*' $(BUILD)/tests/test_bodies"; fi; \
	  if [ "$(TEST_EXTRA)" = 1 ]; then \
	    echo "test_bodies_pbf_cases_on_simd SPH_TEST_BACKEND=simd SPH_TEST_FILTER='test_pbf*' $(BUILD)/tests/test_bodies"; \
	    echo "test_bodies_dfsph_cases_on_simd SPH_TEST_BACKEND=simd SPH_TEST_FILTER='test_dfsph*' $(BUILD)/tests/test_bodies"; \
	    echo "test_pbf_on_simd SPH_TEST_BACKEND=simd $(BUILD)/tests/test_pbf"; fi; \
	  if [ "$(TEST_EXTRA)$(SIMD_DISPATCH)" = 11 ]; then \
	    echo "test_simd_on_the_sse2_path SPH_SIMD_ISA=sse2 $(BUILD)/tests/test_simd"; fi; \
	  for t in $(filter $(TESTS_LONG_FIRST:%=$(BUILD)/tests/%),$(RUN_TESTS)); do echo "$$(basename $$t) $$t"; done; \
	  for be in $$( [ "$(TEST_EXTRA)" = 1 ] && echo simd ) $$( [ "$(TEST_EXTRA)$(OPENCL)" = 11 ] && echo opencl ); do \
	    echo "stability_suite_on_$$be SPH_TEST_BACKEND=$$be $(BUILD)/tests/test_stability"; done; \
	  for t in $(filter-out $(TESTS_LONG_FIRST:%=$(BUILD)/tests/%),$(RUN_TESTS)); do echo "$$(basename $$t) $$t"; done; \
	  if [ "$(TEST_EXTRA)" = 1 ]; then echo "test_api_on_simd SPH_TEST_BACKEND=simd $(BUILD)/tests/test_api"; fi; \
	  if [ "$(TEST_EXTRA)" = 1 ] && [ "$(OPENCL)" = 1 ]; then \
	    echo "test_api_on_opencl SPH_TEST_BACKEND=opencl $(BUILD)/tests/test_api"; fi; \
	  echo "examples/minimal $(BUILD)/examples/minimal"; \
	  echo "examples/game_loop $(BUILD)/examples/game_loop --frames 60"; \
	  echo "fuzz_corpus_replay $(BUILD)/tests/fuzz_replay fuzz/corpus/*"; \
	  echo "accuracy_smoke bench/accuracy_smoke.sh $(BUILD)"; \
	  echo "usage_texts tests/test_usage.sh $(BUILD)"; \
	  if [ "$(BOX2D)$(TEST_EXTRA)" = 11 ]; then \
	    echo "examples/box2d_splash $(BUILD)/examples/box2d_splash --seconds 3"; fi; \
	} | tests/run_tests.sh $(TEST_LOGS) $(TEST_JOBS)

# The fast subset (well under a minute on 2 cores): the headers as C++, the
# kernels, grid, task, API, allocation, snapshot and Pareto tests, the
# minimal example and the fuzz corpus. Same runner and logs as make test.
CHECK_TESTS = test_kernels test_grid test_tasks test_api test_alloc test_snapshot test_pareto
check: $(CHECK_TESTS:%=$(BUILD)/tests/%) $(BUILD)/examples/minimal $(BUILD)/tests/fuzz_replay $(BUILD)/cxx_check.cpp
	@{ $(CXX_CHECK_JOB); \
	  for t in $(CHECK_TESTS); do echo "$$t $(BUILD)/tests/$$t"; done; \
	  echo "examples/minimal $(BUILD)/examples/minimal"; \
	  echo "fuzz_corpus_replay $(BUILD)/tests/fuzz_replay fuzz/corpus/*"; \
	} | tests/run_tests.sh $(TEST_LOGS)/check $(TEST_JOBS)

# Renders the 2D dam break (surface style, the frame solver, 640x360, 90
# frames of 1/30 s) to out/frames, the crates splash to out/frames_splash and
# the 3D dam (screen-space fluid) to out/frames_3d, and makes one animation of
# all three, out/demo.gif. DEMO_ARGS adds flags for every render_osmesa run, e.g.
#   make demo DEMO_ARGS="--width 128 --height 128 --frames 10"
# DEMO_DAM / DEMO_SPLASH / DEMO_3D are each scene's own flags.
DEMO_ARGS ?=
DEMO_DAM ?= --scene dam2d --n 6000 --frames 90
DEMO_SPLASH ?= --scene splash2d --n 3000 --frames 60
DEMO_3D ?= --scene dam3d --n 4000 --frames 60
DEMO_OUT = out
demo: deps-demo $(BUILD)/examples/render_osmesa
	@rm -rf $(DEMO_OUT)/frames $(DEMO_OUT)/frames_splash $(DEMO_OUT)/frames_3d $(DEMO_OUT)/gif $(DEMO_OUT)/demo.gif
	$(BUILD)/examples/render_osmesa $(DEMO_DAM) --out $(DEMO_OUT)/frames $(DEMO_ARGS)
	$(BUILD)/examples/render_osmesa $(DEMO_SPLASH) --out $(DEMO_OUT)/frames_splash $(DEMO_ARGS)
	$(BUILD)/examples/render_osmesa $(DEMO_3D) --out $(DEMO_OUT)/frames_3d $(DEMO_ARGS)
	@echo "demo: converting frames to GIF (ImageMagick) and assembling $(DEMO_OUT)/demo.gif (gifsicle)"
	@mkdir -p $(DEMO_OUT)/gif
	@for f in $(DEMO_OUT)/frames/frame_*.png; do \
	  convert "$$f" "$(DEMO_OUT)/gif/a_$$(basename "$$f" .png).gif" || exit 1; done
	@for f in $(DEMO_OUT)/frames_splash/frame_*.png; do \
	  convert "$$f" "$(DEMO_OUT)/gif/b_$$(basename "$$f" .png).gif" || exit 1; done
	@for f in $(DEMO_OUT)/frames_3d/frame_*.png; do \
	  convert "$$f" "$(DEMO_OUT)/gif/c_$$(basename "$$f" .png).gif" || exit 1; done
	@gifsicle --delay 3 --loopcount=forever -O2 --colors 256 $(DEMO_OUT)/gif/a_frame_*.gif \
	  $(DEMO_OUT)/gif/b_frame_*.gif $(DEMO_OUT)/gif/c_frame_*.gif -o $(DEMO_OUT)/demo.gif
	@rm -rf $(DEMO_OUT)/gif
	@echo "demo: wrote $(DEMO_OUT)/frames/frame_NNNN.png, $(DEMO_OUT)/frames_splash/, $(DEMO_OUT)/frames_3d/ and" \
	  "$(DEMO_OUT)/demo.gif ($$(du -k $(DEMO_OUT)/demo.gif | cut -f1) KB)"

bench-frames: $(BUILD)/sph_bench
	bench/run_frames.sh $(BUILD)

$(BUILD)/sph_bench: bench/sph_bench.c $(BUILD)/libsph.a
	$(CC) $(APP_CFLAGS) $< -o $@ $(BUILD)/libsph.a $(LDLIBS_LIB)

$(BUILD)/sph_accuracy: bench/sph_accuracy.c bench/pareto.h bench/drop_oscillation.h bench/koshizuka_oka.h bench/martin_moyce.h bench/viscous_flows.h $(BUILD)/libsph.a
	$(CC) $(APP_CFLAGS) $< -o $@ $(BUILD)/libsph.a $(LDLIBS_LIB)

$(BUILD)/sph_scale_accuracy: bench/sph_scale_accuracy.c bench/dam_front.h bench/koshizuka_oka.h bench/martin_moyce.h bench/standing_wave.h $(BUILD)/libsph.a
	$(CC) $(APP_CFLAGS) $< -o $@ $(BUILD)/libsph.a $(LDLIBS_LIB)

# The accuracy-vs-time study: docs/accuracy.md and its plots (FULL=1: all of it).
accuracy: $(BUILD)/sph_accuracy $(BUILD)/sph_scale_accuracy
	@./.ci/install-deps gnuplot-nox
	$(BUILD)/sph_accuracy --out docs $(if $(FULL),--full,) --commit "$$(git rev-parse --short HEAD 2>/dev/null || echo unknown)" \
	  --command "make accuracy$(if $(FULL), FULL=1,)"
	$(BUILD)/sph_scale_accuracy --out docs $(if $(FULL),--full,) --commit "$$(git rev-parse --short HEAD 2>/dev/null || echo unknown)" \
	  --command "make accuracy$(if $(FULL), FULL=1,)"
	for f in docs/accuracy_*.dat; do c=$$(basename $$f .dat); c=$${c#accuracy_}; \
	  gnuplot -e "case='$$c'; dir='docs'" bench/plot_accuracy.gp || exit 1; done

# Runs the standard benchmark set and writes docs/bench.md. The figures are
# for this machine, so the SIMD files are built with -march=native (AVX-512
# here) in their own BUILD dir; BENCH_SIMD=sse2 etc. measures another choice.
BENCH_SIMD ?= native
bench:
	$(MAKE) BUILD=build/bench-$(BENCH_SIMD) SIMD=$(BENCH_SIMD) build/bench-$(BENCH_SIMD)/sph_bench
	./bench/run_bench.sh build/bench-$(BENCH_SIMD) $(BENCH_SIMD)
# Only the effect cost section of docs/bench.md (a few minutes instead of the whole set).
# Is a disabled effect free? Pressure-only time with the surface-tension and
# adhesion code compiled in against a build where it is compiled out.
bench-zero-cost:
	bench/effects_compiled_out.sh

bench-effects:
	$(MAKE) BUILD=build/bench-$(BENCH_SIMD) SIMD=$(BENCH_SIMD) build/bench-$(BENCH_SIMD)/sph_bench
	./bench/run_bench.sh build/bench-$(BENCH_SIMD) $(BENCH_SIMD) effects

# The long stability cases (a resting tank for 100k substeps).
test-soak: deps-test $(BUILD)/tests/soak_tank
	$(BUILD)/tests/soak_tank

# libFuzzer over random API call sequences (needs clang and libclang-rt-14-dev).
FUZZ_SECONDS ?= 60
FUZZ_CC ?= clang
$(BUILD)/fuzz/fuzz_api: fuzz/fuzz_api.c $(SPH_SOURCES) include/sph.h
	@mkdir -p $(dir $@)
	$(FUZZ_CC) -std=c99 -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined \
		-Iinclude -Isrc fuzz/fuzz_api.c $(SPH_SOURCES) -lm -o $@
fuzz: $(BUILD)/fuzz/fuzz_api
	@mkdir -p $(BUILD)/fuzz/corpus
	$(BUILD)/fuzz/fuzz_api -max_total_time=$(FUZZ_SECONDS) -rss_limit_mb=2048 -print_final_stats=1 \
		$(BUILD)/fuzz/corpus fuzz/corpus

# The fuzz corpus (fuzz/corpus: seeds and every crasher found) replayed
# without libFuzzer, as a regression test in every build.
$(BUILD)/tests/fuzz_replay: fuzz/fuzz_replay.c fuzz/fuzz_api.c $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) fuzz/fuzz_replay.c fuzz/fuzz_api.c -o $@ $(BUILD)/libsph.a $(LDLIBS_LIB)
fuzz-replay: $(BUILD)/tests/fuzz_replay
	$(BUILD)/tests/fuzz_replay fuzz/corpus/*

# Core tests under valgrind memcheck (CI runs this). Built without OpenCL:
# the ICD and PoCL's LLVM keep memory valgrind reports as lost, and the
# OpenCL path has its own leak test (tests/test_opencl.c counts its objects).
VALGRIND_TESTS = test_kernels test_grid test_api test_alloc test_snapshot test_conservation
valgrind:
	$(MAKE) BUILD=build/valgrind OPENCL=0 $(VALGRIND_TESTS:%=build/valgrind/tests/%)
	@for t in $(VALGRIND_TESTS); do \
	  echo "valgrind_$$t valgrind -q --error-exitcode=99 --leak-check=full build/valgrind/tests/$$t"; done | \
	  tests/run_tests.sh build/valgrind/test-logs $(TEST_JOBS)

# make install PREFIX=/usr/local [DESTDIR=...]: headers, static and shared
# library (with its SONAME links), the Box2D adapter, pkg-config files and the
# CMake package (find_package(libsph)). The .pc's Libs.private and the CMake
# static target carry what this build linked (LDLIBS_LIB).
PREFIX ?= /usr/local
LIBDIR = $(DESTDIR)$(PREFIX)/lib
SPH_CMAKE_STATIC_LIBS = $(subst $(space),;,$(strip $(patsubst -l%,%,$(subst -pthread,Threads::Threads,$(LDLIBS_LIB)))))
empty :=
space := $(empty) $(empty)
install: lib
	install -d $(DESTDIR)$(PREFIX)/include $(LIBDIR)/pkgconfig $(LIBDIR)/cmake/libsph
	install -m 644 include/sph.h $(OPENCL_HEADER) $(if $(BOX2D_LIB),include/sph_box2d.h) $(DESTDIR)$(PREFIX)/include/
	install -m 644 $(BUILD)/libsph.a $(BOX2D_LIB) $(LIBDIR)/
	install -m 755 $(BUILD)/libsph.so.$(SPH_VERSION_STR) $(LIBDIR)/
	ln -sf libsph.so.$(SPH_VERSION_STR) $(LIBDIR)/$(SPH_SONAME)
	ln -sf $(SPH_SONAME) $(LIBDIR)/libsph.so
	sed -e 's|@PREFIX@|$(PREFIX)|' -e 's|@VERSION@|$(SPH_VERSION_STR)|' -e 's|@LIBS_PRIVATE@|$(LDLIBS_LIB)|' \
		cmake/libsph.pc.in > $(LIBDIR)/pkgconfig/libsph.pc
	$(if $(BOX2D_LIB),sed -e 's|@PREFIX@|$(PREFIX)|' -e 's|@VERSION@|$(SPH_VERSION_STR)|' \
		-e 's|@BOX2D_LIBS@|$(BOX2D_LIBS)|' cmake/libsph-box2d.pc.in > $(LIBDIR)/pkgconfig/libsph-box2d.pc)
	sed -e 's|@SPH_VERSION@|$(SPH_VERSION_STR)|' -e 's|@SPH_SOVERSION@|$(SPH_SOVERSION)|' \
		-e 's|@SPH_STATIC_LIBS@|$(SPH_CMAKE_STATIC_LIBS)|' cmake/libsphConfig.cmake.in > $(LIBDIR)/cmake/libsph/libsphConfig.cmake

# Install, consume (pkg-config, CMake), exported symbols, plain-cc build.
test-install: lib
	./tests/test_install.sh $(BUILD) $(if $(BOX2D_LIB),1,0)

# ARM64 with the NEON SIMD path, cross-compiled and run under qemu-user
# (Debian gcc-aarch64-linux-gnu, libc6-dev-arm64-cross, qemu-user and
# libcmocka-dev:arm64 through dpkg --add-architecture arm64). -L / runs the
# binaries on the multiarch arm64 libc that libcmocka:arm64 was built for.
ARM64_TESTS = test_kernels test_simd test_api
test-arm64:
	$(MAKE) CC=aarch64-linux-gnu-gcc BUILD=build/arm64 SIMD=neon OPENCL=0 \
		$(ARM64_TESTS:%=build/arm64/tests/%)
	@# under qemu (about 25x slower) test_simd leaves out its longest case,
	@# the surface-tension position run (the forces' parity still runs)
	@for t in $(ARM64_TESTS); do echo "== qemu-aarch64 $$t (NEON)"; \
	  SPH_TEST_SKIP=test_surface_position_parity qemu-aarch64 -L / build/arm64/tests/$$t || exit 1; done

# Windows: the library cross-built with mingw-w64 (Debian gcc-mingw-w64-x86-64;
# no OpenCL, no Box2D), the core tests statically linked and run under wine
# (Debian wine64), and sph.dll with examples/minimal linked against its import
# library (SPH_DLL: dllimport), also run. Debian has no mingw cmocka, so the
# tests build against tests/mingw/cmocka.h, a stand-in for the part of its
# API they use. The wine prefix lives in the BUILD dir (created on first use).
WIN_CC ?= x86_64-w64-mingw32-gcc
WIN_BUILD ?= build/mingw
WINE ?= $(shell command -v wine64 2>/dev/null || echo /usr/lib/wine/wine64)
WIN_TESTS = test_kernels test_grid test_tasks test_api test_snapshot test_simd
WIN_ENV = WINEPREFIX=$(abspath $(WIN_BUILD))/wineprefix WINEDEBUG=-all WINEDLLOVERRIDES="mscoree,mshtml="
.PHONY: test-windows
test-windows:
	@./.ci/install-deps gcc-mingw-w64-x86-64 wine64
	$(MAKE) CC=$(WIN_CC) BUILD=$(WIN_BUILD) OPENCL=0 BOX2D=0 $(WIN_TESTS:%=$(WIN_BUILD)/tests/%.exe) \
		$(WIN_BUILD)/minimal_dll.exe
	@for t in $(WIN_TESTS); do echo "== wine $$t"; \
	  $(WIN_ENV) $(WINE) $(WIN_BUILD)/tests/$$t.exe > $(WIN_BUILD)/$$t.log 2>&1 || { cat $(WIN_BUILD)/$$t.log; exit 1; }; \
	  grep -E "^\[  (PASSED|FAILED|SKIPPED) " $(WIN_BUILD)/$$t.log; done
	@echo "== wine examples/minimal against sph.dll"
	@cd $(WIN_BUILD) && $(WIN_ENV) $(WINE) ./minimal_dll.exe

# The Windows rules (used through test-windows, CC a mingw-w64 compiler).
$(BUILD)/tests/%.exe: tests/%.c tests/test_util.h tests/test_poison.h tests/mingw/cmocka.h $(BUILD)/libsph.a
	@mkdir -p $(dir $@)
	$(CC) $(APP_CFLAGS) -Itests/mingw $< -o $@ $(BUILD)/libsph.a -static $(LDLIBS_LIB)

$(BUILD)/sph.dll: $(OBJS)
	$(CC) -shared -o $@ $^ -Wl,--out-implib,$(BUILD)/libsph.dll.a -static $(LDLIBS_LIB)

$(BUILD)/minimal_dll.exe: examples/minimal.c include/sph.h $(BUILD)/sph.dll
	$(CC) $(APP_CFLAGS) -DSPH_DLL $< -o $@ $(BUILD)/libsph.dll.a

# Static analysis: cppcheck and clang-tidy (.clang-tidy) on src/.
lint:
	cppcheck --quiet --enable=warning,performance,portability --std=c99 --error-exitcode=1 \
		-Iinclude -Isrc src/
	@# two files at a time (CI has 2 cores); xargs fails if any run does
	ls src/*.c | xargs -P2 -n1 sh -c 'clang-tidy --quiet "$$0" -- -std=c99 -Iinclude -Isrc'

# API reference from the public headers (Doxygen): build/docs/html. Fails on
# any warning, e.g. an undocumented public symbol.
docs:
	@./.ci/install-deps doxygen
	@mkdir -p build/docs
	doxygen docs/Doxyfile
	@if [ -s build/docs/warnings.txt ]; then cat build/docs/warnings.txt; echo "make docs: warnings"; exit 1; fi
	@echo "make docs: build/docs/html/index.html, no warnings"

# clang-format (.clang-format) over every C, C++ and OpenCL source.
FORMAT_FILES = $(wildcard include/*.h src/*.c src/*.cpp src/*.h tests/*.c tests/*.cpp tests/*.h tests/mingw/*.h examples/*.c examples/*.cpp bench/*.c bench/*.h \
	fuzz/*.c cl/*.cl tests/install_consumer/*.cpp)
format:
	clang-format -i $(FORMAT_FILES)
format-check:
	clang-format --dry-run --Werror $(FORMAT_FILES)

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
