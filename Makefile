# shearwarp: build, test and demo.  See README.md.
#
#   make            bin/coordinator (and the library build/<cfg>/libshearwarp.a)
#   make test       all cmocka tests
#   make check-asan the same tests under AddressSanitizer + UBSan
#   make demo       install what is missing, build, render the demo scene
#   make deps       install libuv, zlib and cmocka (Debian packages) if missing
#   make CC=clang   the same with clang

CC      ?= cc
CFLAGS  ?= -O2 -g
BUILD   ?= build/release
SW_CFLAGS = -std=c11 -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes \
            -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE -pthread
PKG_CONFIG ?= pkg-config
DEPS_PKGS  = libuv zlib
TEST_PKGS  = cmocka
DEB_PKGS   = libuv1-dev zlib1g-dev libcmocka-dev pkg-config

PKG_CFLAGS := $(shell $(PKG_CONFIG) --cflags $(DEPS_PKGS) 2>/dev/null)
PKG_LIBS   := $(shell $(PKG_CONFIG) --libs $(DEPS_PKGS) 2>/dev/null)
TEST_CFLAGS := $(shell $(PKG_CONFIG) --cflags $(TEST_PKGS) 2>/dev/null)
TEST_LIBS   := $(shell $(PKG_CONFIG) --libs $(TEST_PKGS) 2>/dev/null)

CPPFLAGS += -Icommon/include
ALL_CFLAGS = $(SW_CFLAGS) $(CPPFLAGS) $(PKG_CFLAGS) $(CFLAGS)
LDLIBS  += $(PKG_LIBS) -lm -pthread

LIB_SRC  := $(wildcard common/src/*.c)
LIB_OBJ  := $(patsubst common/src/%.c,$(BUILD)/common/%.o,$(LIB_SRC))
LIB      := $(BUILD)/libshearwarp.a
COORD_SRC := $(wildcard coordinator/*.c)
COORD_OBJ := $(patsubst coordinator/%.c,$(BUILD)/coordinator/%.o,$(COORD_SRC))
TEST_SRC := $(wildcard tests/test_*.c)
TEST_BIN := $(patsubst tests/%.c,$(BUILD)/tests/%,$(TEST_SRC))
TEST_HELPER_SRC := $(filter-out tests/test_%.c,$(wildcard tests/*.c))
TEST_HELPER_OBJ := $(patsubst tests/%.c,$(BUILD)/tests/%.o,$(TEST_HELPER_SRC))

# bin/ always holds the release build; other configurations stay in $(BUILD).
BINDIR ?= $(if $(filter build/release,$(BUILD)),bin,$(BUILD)/bin)

.PHONY: all test check-asan demo deps clean tests-build
all: $(BINDIR)/coordinator

$(BUILD)/common/%.o: common/src/%.c $(wildcard common/include/*.h common/src/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) -c -o $@ $<

$(LIB): $(LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	$(AR) rcs $@ $^

$(BUILD)/coordinator/%.o: coordinator/%.c $(wildcard common/include/*.h coordinator/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) -Icoordinator -c -o $@ $<

$(BINDIR)/coordinator: $(COORD_OBJ) $(LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -o $@ $(COORD_OBJ) $(LIB) $(LDFLAGS) $(LDLIBS)

$(BUILD)/tests/%.o: tests/%.c $(wildcard common/include/*.h tests/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) $(TEST_CFLAGS) -c -o $@ $<

$(BUILD)/tests/test_%: $(BUILD)/tests/test_%.o $(TEST_HELPER_OBJ) $(LIB)
	$(CC) $(CFLAGS) -o $@ $< $(TEST_HELPER_OBJ) $(LIB) $(LDFLAGS) $(TEST_LIBS) $(LDLIBS)

tests-build: $(TEST_BIN) $(BINDIR)/coordinator

# Runs every test binary; tests/run.sh prints each suite and a total line.
test: tests-build
	SW_BIN=$(BINDIR) ./tests/run.sh $(TEST_BIN)

check-asan:
	$(MAKE) BUILD=build/asan CC=$(CC) \
	  CFLAGS="-O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all" \
	  LDFLAGS="-fsanitize=address,undefined" test

deps:
	@missing=""; \
	for p in $(DEPS_PKGS) $(TEST_PKGS); do \
	  $(PKG_CONFIG) --exists $$p 2>/dev/null || missing="$$missing $$p"; \
	done; \
	if [ -z "$$missing" ]; then echo "deps: libuv, zlib and cmocka are installed"; \
	elif [ "$$(id -u)" = 0 ]; then \
	  echo "deps: installing$$missing"; \
	  apt-get update && apt-get install -y $(DEB_PKGS); \
	else \
	  echo "deps: missing$$missing; run: sudo apt-get install -y $(DEB_PKGS)"; exit 1; \
	fi

DEMO_OUT ?= demo.png
demo: deps
	$(MAKE) all
	$(BINDIR)/coordinator render --volume phantom:128 --tf docs/phantom.tf --azimuth 30 \
	  --elevation 20 --size 512x512 --shade --out $(DEMO_OUT)
	@echo "demo: wrote $(DEMO_OUT)"

clean:
	rm -rf build bin
