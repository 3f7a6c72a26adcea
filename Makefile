# libsph: plain Makefile, no configuration step. Sources come from sources.mk,
# which CMakeLists.txt reads too, so the two builds cannot drift.
#   make                 build/libsph.a and build/libsph.so
#   make test            build and run the cmocka tests
#   make SANITIZE=1 test the same under AddressSanitizer + UBSan
#   make demo            install missing Debian packages, run the dam-break demo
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

WARN = -Wall -Wextra -Werror
# -ffp-contract=off: no fused multiply-add behind our back, so paths can agree bitwise.
LIB_CFLAGS = -std=c99 -pedantic $(WARN) $(OPT) -g -ffp-contract=off -fPIC -fvisibility=hidden \
	-DSPH_BUILD_SHARED -Iinclude -Isrc $(SAN_FLAGS) $(CFLAGS)
APP_CFLAGS = -std=c99 $(WARN) $(OPT) -g -ffp-contract=off -Iinclude -Isrc $(SAN_FLAGS) $(CFLAGS)
LDLIBS_LIB = -lm

CMOCKA_CFLAGS := $(shell pkg-config --cflags cmocka 2>/dev/null)
CMOCKA_LIBS := $(shell pkg-config --libs cmocka 2>/dev/null || echo -lcmocka)

OBJS = $(SPH_SOURCES:src/%.c=$(BUILD)/obj/%.o)
DEPS = $(OBJS:.o=.d)
TEST_BINS = $(SPH_TESTS:%=$(BUILD)/tests/%)
EXAMPLE_BINS = $(SPH_EXAMPLES:%=$(BUILD)/examples/%)

# Debian packages each target needs (installed by `make deps` when missing).
DEPS_BUILD = build-essential pkg-config
DEPS_TEST = libcmocka-dev

.PHONY: all lib test examples demo deps deps-test clean
all: lib
lib: $(BUILD)/libsph.a $(BUILD)/libsph.so

$(BUILD)/obj/%.o: src/%.c
	@mkdir -p $(dir $@)
	$(CC) $(LIB_CFLAGS) -MMD -MP -c $< -o $@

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

examples: $(EXAMPLE_BINS)

# Runs every test program; each prints cmocka's summary. Fails if any fails.
test: deps-test $(TEST_BINS) $(BUILD)/examples/minimal
	@fail=0; for t in $(TEST_BINS); do \
	  echo "== $$t"; $$t || fail=1; done; \
	echo "== header as C++"; \
	  printf '#include "sph.h"\nint main(void){return sph_version()==SPH_VERSION?0:1;}\n' > $(BUILD)/cxx_check.cpp && \
	  $${CXX:-c++} -Wall -Wextra -Werror -Iinclude -fsyntax-only $(BUILD)/cxx_check.cpp || fail=1; \
	echo "== examples/minimal"; $(BUILD)/examples/minimal > /dev/null || fail=1; \
	if [ $$fail -ne 0 ]; then echo "make test: FAILED"; exit 1; fi; echo "make test: all passed"

DEMO_ARGS ?= --n 4000 --time 1.0
demo: deps $(BUILD)/examples/dam_break
	$(BUILD)/examples/dam_break $(DEMO_ARGS)

# Installs missing Debian packages when run as root; otherwise says what is missing.
deps:
	@./.ci/install-deps $(DEPS_BUILD) $(DEPS_TEST)
deps-test:
	@./.ci/install-deps $(DEPS_BUILD) $(DEPS_TEST)

clean:
	rm -rf $(BUILD)

-include $(DEPS)
