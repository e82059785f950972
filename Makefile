# shearwarp: build, test and demo.  See README.md.
#
#   make            bin/coordinator, bin/worker (and the library build/<cfg>/libshearwarp.a)
#   make test       all cmocka tests
#   make check-asan the same tests under AddressSanitizer + UBSan
#   make demo       install what is missing, build, render the demo scene
#   make deps       install libuv, zlib, libsodium, cmocka and gnuplot (Debian packages) if missing,
#                   and as root the lab test bed's openssh-server and iproute2
#   make CC=clang   the same with clang
#   make bench-volpack  bin/coordinator with VolPack (bench --with-volpack), VolPack alignment test
#   make paper      the paper's experiments, measured and modelled (README)

CC      ?= cc
CFLAGS  ?= -O2 -g
BUILD   ?= build/release
SW_CFLAGS = -std=c11 -Wall -Wextra -Werror -Wshadow -Wstrict-prototypes \
            -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE -pthread
PKG_CONFIG ?= pkg-config
DEPS_PKGS  = libuv zlib libsodium
# coordinator view: the web side on the cluster's libuv loop, and its JPEG frames.
DEPS_PKGS += libwebsockets libturbojpeg
TEST_PKGS  = cmocka
DEB_PKGS   = libuv1-dev zlib1g-dev libsodium-dev libcmocka-dev pkg-config libgdcm-dev libnifti2-dev g++ \
             libwebsockets-dev libturbojpeg0-dev
# Programs the README's features run: gnuplot draws bench --sweep's PNG plot
# (without it the plot is an SVG of our own).
DEB_TOOLS  = gnuplot-nox chromium
TOOLS      = gnuplot chromium
# The lab test bed (scripts/lab, tests/lab.sh): an sshd per workstation, ip
# and tc for the namespaces and links.  It runs as root only, so `make deps`
# installs these only when run as root.
DEB_LAB    = openssh-server iproute2
LAB_TOOLS  = /usr/sbin/sshd /usr/bin/ssh /usr/sbin/ip /usr/sbin/tc

PKG_CFLAGS := $(shell $(PKG_CONFIG) --cflags $(DEPS_PKGS) 2>/dev/null)
PKG_LIBS   := $(shell $(PKG_CONFIG) --libs $(DEPS_PKGS) 2>/dev/null)
TEST_CFLAGS := $(shell $(PKG_CONFIG) --cflags $(TEST_PKGS) 2>/dev/null)
TEST_LIBS   := $(shell $(PKG_CONFIG) --libs $(TEST_PKGS) 2>/dev/null)

# The library, one folder a layer, each using only the ones before it:
# base (errors, files, the clock, images), data (volumes, readers,
# transfer functions), render (shear-warp, the reference), cluster (the
# wire protocol, authentication, partitions, the two engines).
LAYERS   := base data render cluster
CPPFLAGS += $(addprefix -Icommon/,$(LAYERS))
LIB_HDR  := $(wildcard $(addsuffix /*.h,$(addprefix common/,$(LAYERS))))
ALL_CFLAGS = $(SW_CFLAGS) $(CPPFLAGS) $(PKG_CFLAGS) $(CFLAGS)
LDLIBS  += $(PKG_LIBS) -lm -pthread

# Clinical formats (issue 14): DICOM through GDCM (one C++ file,
# common/data/dicom.cpp, behind sw_dicom.h) and NIfTI-1/2 through the NIfTI
# C library.  Neither ships a pkg-config file in Debian: the paths are the
# packages' own (libgdcm-dev: /usr/include/gdcm-3.0; libnifti2-dev:
# /usr/include/nifti), and `make deps` checks for their headers.
# The C++ compiler that goes with CC (make CC=clang: clang++).
ifeq ($(origin CXX),default)
CXX := $(if $(findstring clang,$(notdir $(CC))),$(subst clang,clang++,$(CC)),g++)
endif
GDCM_INC ?= /usr/include/gdcm-3.0
NIFTI_INC ?= /usr/include/nifti
CLINICAL_LIBS = -lgdcmMSFF -lgdcmDSED -lgdcmDICT -lgdcmIOD -lgdcmCommon -lnifti2 -lznz -lstdc++
CPPFLAGS += -I$(NIFTI_INC)
LDLIBS   += $(CLINICAL_LIBS)
# C++ for the GDCM bridge: the C flags that mean the same there (no -std=c11,
# no -Wstrict-prototypes).  After CFLAGS, SW_CXX_NOSAN: UBSan's vptr (and
# clang's function) checks need its C++ runtime part, which a C link lacks.
SW_CXXFLAGS = -std=c++17 -Wall -Wextra -Werror -D_POSIX_C_SOURCE=200809L -D_DEFAULT_SOURCE \
              -pthread -isystem $(GDCM_INC)
SW_CXX_NOSAN = -fno-sanitize=vptr $(if $(findstring clang,$(CXX)),-fno-sanitize=function)

LIB_SRC  := $(wildcard $(addsuffix /*.c,$(addprefix common/,$(LAYERS))))
LIB_OBJ  := $(patsubst common/%.c,$(BUILD)/common/%.o,$(LIB_SRC))
LIB_CXX_SRC := $(wildcard $(addsuffix /*.cpp,$(addprefix common/,$(LAYERS))))
LIB_OBJ  += $(patsubst common/%.cpp,$(BUILD)/common/%.o,$(LIB_CXX_SRC))
LIB      := $(BUILD)/libshearwarp.a
COORD_SRC := $(wildcard coordinator/*.c)
# VolPack side by side exists only in `make bench-volpack` (SW_WITH_VOLPACK=1).
SW_WITH_VOLPACK ?= 0
ifeq ($(SW_WITH_VOLPACK),1)
CPPFLAGS += -DSW_WITH_VOLPACK
LDLIBS   += -lvolpack
else
COORD_SRC := $(filter-out coordinator/volpack.c,$(COORD_SRC))
endif
COORD_OBJ := $(patsubst coordinator/%.c,$(BUILD)/coordinator/%.o,$(COORD_SRC))
# Everything of the coordinator but main.c and the conditional volpack.c is
# a library, which bin/coordinator and the tests link.
COORD_LIB_OBJ := $(filter-out $(BUILD)/coordinator/main.o $(BUILD)/coordinator/volpack.o,$(COORD_OBJ))
COORD_LIB := $(BUILD)/libcoordinator.a
COORD_MAIN_OBJ := $(filter-out $(COORD_LIB_OBJ),$(COORD_OBJ))
# coordinator view's page (web/) is compiled in: served from memory.
VIEW_WEB := $(sort $(wildcard web/*.html web/*.js web/*.css))
COORD_LIB_OBJ += $(BUILD)/gen/view_assets.o
WORKER_SRC := $(wildcard worker/*.c)
WORKER_OBJ := $(patsubst worker/%.c,$(BUILD)/worker/%.o,$(WORKER_SRC))
TEST_SRC := $(wildcard tests/test_*.c)
TEST_BIN := $(patsubst tests/%.c,$(BUILD)/tests/%,$(TEST_SRC))
TEST_HELPER_SRC := $(filter-out tests/test_%.c,$(wildcard tests/*.c))
TEST_HELPER_OBJ := $(patsubst tests/%.c,$(BUILD)/tests/obj/%.o,$(TEST_HELPER_SRC))

# bin/ always holds the release build; other configurations stay in $(BUILD).
BINDIR ?= $(if $(filter build/release,$(BUILD)),bin,$(BUILD)/bin)

.PHONY: all test check-asan demo deps clean tests-build FORCE bench-volpack volpack-test
all: $(BINDIR)/coordinator $(BINDIR)/worker

# Keep the test objects (make would otherwise delete them as intermediates).
.SECONDARY:

# $(BUILD)/flags records the compiler and flags; it changes (and everything in
# $(BUILD) is rebuilt) when they do, e.g. `make CC=clang` after `make`.
FLAGS_STAMP := $(BUILD)/flags
FLAGS_NOW = $(CC) $(CXX) $(SW_CXXFLAGS) $(SW_CXX_NOSAN) $(ALL_CFLAGS) $(TEST_CFLAGS) $(LDFLAGS) $(TEST_LIBS) $(LDLIBS)
$(FLAGS_STAMP): FORCE
	@mkdir -p $(dir $@)
	@echo '$(FLAGS_NOW)' | cmp -s - $@ || echo '$(FLAGS_NOW)' > $@

$(BUILD)/common/%.o: common/%.c $(LIB_HDR) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) -c -o $@ $<

# The vector compositing kernels: each file alone is built for its instruction
# set, without fused multiply-adds so that its images equal the portable
# loop's bit for bit; composite.c calls it only on a CPU that has the set.
ifneq ($(filter x86_64%,$(shell $(CC) -dumpmachine 2>/dev/null)),)
$(BUILD)/common/render/composite_avx2.o: ALL_CFLAGS += -mavx2 -mbmi2 -ffp-contract=off
$(BUILD)/common/render/composite_avx512.o: ALL_CFLAGS += -mavx512f -mavx512bw -mavx512vl \
  -mavx512dq -mbmi2 -ffp-contract=off
endif

# The MIP loop's bound over a tile's columns is a plain max (min), which
# gcc vectorizes only with its full cost model (clang does at -O2 and has
# no such option); the image does not depend on it.
$(BUILD)/common/render/mip.o: ALL_CFLAGS += $(if $(findstring clang,$(notdir $(CC))),,-fvect-cost-model=dynamic)

$(BUILD)/common/%.o: common/%.cpp $(LIB_HDR) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) $(SW_CXXFLAGS) $(CPPFLAGS) $(CFLAGS) $(SW_CXX_NOSAN) -c -o $@ $<

$(LIB): $(LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	$(AR) rcs $@ $^

$(BUILD)/coordinator/%.o: coordinator/%.c $(LIB_HDR) $(wildcard coordinator/*.h) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) -Icoordinator -c -o $@ $<

$(BUILD)/gen/view_assets.c: $(VIEW_WEB) scripts/embed-web.sh
	@mkdir -p $(dir $@)
	scripts/embed-web.sh $(VIEW_WEB) > $@.tmp && mv $@.tmp $@

$(BUILD)/gen/view_assets.o: $(BUILD)/gen/view_assets.c coordinator/view_assets.h $(FLAGS_STAMP)
	$(CC) $(ALL_CFLAGS) -Icoordinator -c -o $@ $<

$(COORD_LIB): $(COORD_LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@
	$(AR) rcs $@ $^

$(BINDIR)/coordinator: $(COORD_MAIN_OBJ) $(COORD_LIB) $(LIB) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -o $@ $(COORD_MAIN_OBJ) $(COORD_LIB) $(LIB) $(LDFLAGS) $(LDLIBS)

$(BUILD)/worker/%.o: worker/%.c $(LIB_HDR) $(wildcard worker/*.h) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) -c -o $@ $<

$(BINDIR)/worker: $(WORKER_OBJ) $(LIB) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -o $@ $(WORKER_OBJ) $(LIB) $(LDFLAGS) $(LDLIBS)

# Test objects go in tests/obj, so that $(BUILD)/tests/test_* are the binaries only.
# Tests link the coordinator's library (its headers are under -Icoordinator).
$(BUILD)/tests/obj/%.o: tests/%.c $(LIB_HDR) $(wildcard tests/*.h coordinator/*.h) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) $(TEST_CFLAGS) -Icoordinator -c -o $@ $<

$(BUILD)/tests/test_%: $(BUILD)/tests/obj/test_%.o $(TEST_HELPER_OBJ) $(COORD_LIB) $(LIB) $(FLAGS_STAMP)
	$(CC) $(CFLAGS) -o $@ $< $(TEST_HELPER_OBJ) $(COORD_LIB) $(LIB) $(LDFLAGS) $(TEST_LIBS) $(LDLIBS)

tests-build: $(TEST_BIN) $(BINDIR)/coordinator $(BINDIR)/worker

# Runs every test binary; tests/run.sh prints each suite and a total line.
# The fuzz smoke run comes first so that the test summary is the last line.
# The lab test (tests/lab.sh, after the binaries) counts in that line too; it
# skips itself where the machine does not allow it (not root, ...).
FUZZ_SMOKE ?= 1
LAB_TEST   ?= tests/lab.sh
# coordinator view in headless Chromium; skipped without chromium (not under CI=true).
VIEW_TEST  ?= tests/browser/view.sh
test: tests-build
	@if [ "$(FUZZ_SMOKE)" = 1 ]; then $(MAKE) --no-print-directory fuzz-smoke; fi
	SW_BIN=$(BINDIR) ./tests/run.sh $(TEST_BIN) $(VIEW_TEST) $(LAB_TEST)

# check-asan builds in build/asan, or build/asan-NAME for another compiler
# (make CC=clang check-asan: build/asan-clang), or in BUILD when it is given
# on the command line.
ASAN_BUILD ?= $(if $(filter command line,$(origin BUILD)),$(BUILD),build/asan$(if $(filter default,$(origin CC)),,-$(notdir $(CC))))
check-asan:
	$(MAKE) BUILD=$(ASAN_BUILD) CC=$(CC) \
	  CFLAGS="-O1 -g -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all" \
	  LDFLAGS="-fsanitize=address,undefined" FUZZ_SMOKE=0 LAB_TEST= test

deps:
	@missing=""; \
	command -v $(PKG_CONFIG) >/dev/null 2>&1 || missing=" pkg-config"; \
	for p in $(DEPS_PKGS) $(TEST_PKGS); do \
	  $(PKG_CONFIG) --exists $$p 2>/dev/null || missing="$$missing $$p"; \
	done; \
	for t in $(TOOLS); do command -v $$t >/dev/null 2>&1 || missing="$$missing $$t"; done; \
	for h in $(GDCM_INC)/gdcmImageReader.h $(NIFTI_INC)/nifti2_io.h; do [ -f $$h ] || missing="$$missing $$h"; done; \
	command -v $(CXX) >/dev/null 2>&1 || missing="$$missing $(CXX)"; \
	lab=""; \
	if [ "$$(id -u)" = 0 ]; then \
	  for t in $(LAB_TOOLS); do [ -x $$t ] || { missing="$$missing $$t"; lab="$(DEB_LAB)"; }; done; \
	fi; \
	if [ -z "$$missing" ]; then echo "deps: libuv, zlib, libsodium, libwebsockets, libturbojpeg, cmocka, GDCM, NIfTI, gnuplot and chromium are installed"; \
	elif [ "$$(id -u)" = 0 ]; then \
	  echo "deps: installing$$missing"; \
	  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y $(DEB_PKGS) $(DEB_TOOLS) $$lab; \
	else \
	  echo "deps: missing$$missing; run: sudo apt-get install -y $(DEB_PKGS) $(DEB_TOOLS)"; exit 1; \
	fi

DEMO_OUT ?= demo.png
demo: deps
	$(MAKE) all
	$(BINDIR)/coordinator render --volume phantom:128 --tf docs/phantom.tf --azimuth 30 \
	  --elevation 20 --size 512x512 --shade --out $(DEMO_OUT)
	@echo "demo: wrote $(DEMO_OUT)"

# `make bench-volpack`: Debian's libvolpack1-dev (installed when missing),
# the coordinator built with SW_WITH_VOLPACK (bench --with-volpack) in
# $(VP_BUILD) and copied to bin/coordinator (a later plain `make` that has
# something to rebuild puts the build without VolPack back), and the VolPack
# alignment test, run.
VP_BUILD ?= build/volpack
VP_TEST  := $(BUILD)/tests/volpack/test_volpack
bench-volpack:
	@if echo '#include <volpack.h>' | $(CC) -E -x c - >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ]; then \
	  echo "bench-volpack: installing libvolpack1-dev"; \
	  apt-get update && apt-get install -y libvolpack1-dev; \
	else \
	  echo "bench-volpack: VolPack is missing; run: sudo apt-get install -y libvolpack1-dev"; exit 1; \
	fi
	$(MAKE) SW_WITH_VOLPACK=1 BUILD=$(VP_BUILD) $(VP_BUILD)/bin/coordinator volpack-test
	@mkdir -p bin
	cp $(VP_BUILD)/bin/coordinator bin/coordinator

$(BUILD)/tests/obj/volpack/test_volpack.o: tests/volpack/test_volpack.c $(LIB_HDR) $(wildcard coordinator/*.h tests/*.h) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) $(TEST_CFLAGS) -Icoordinator -Itests -c -o $@ $<

$(VP_TEST): $(BUILD)/tests/obj/volpack/test_volpack.o $(BUILD)/coordinator/volpack.o $(TEST_HELPER_OBJ) $(LIB) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -o $@ $< $(BUILD)/coordinator/volpack.o $(TEST_HELPER_OBJ) $(LIB) $(LDFLAGS) $(TEST_LIBS) $(LDLIBS)

# Only meaningful with SW_WITH_VOLPACK=1 (bench-volpack sets it).
volpack-test: $(VP_TEST)
	SW_BIN=$(BINDIR) ./tests/run.sh $(VP_TEST)

# Fuzzing with libFuzzer (clang).  `make fuzz` builds every tests/fuzz/fuzz_*.c
# against an ASan+UBSan build of the library and runs each for FUZZ_SECONDS
# from its committed seed corpus (tests/fuzz/corpus/NAME), writing what it
# finds to build/fuzz/corpus/NAME; `make test` runs each for a few seconds.
FUZZ_CC      ?= clang
FUZZ_SECONDS ?= 60
FUZZ_BUILD   := build/fuzz
FUZZ_FLAGS   := -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all
FUZZ_NAMES   := $(basename $(notdir $(wildcard tests/fuzz/fuzz_*.c)))
FUZZ_BINS    := $(addprefix $(FUZZ_BUILD)/,$(FUZZ_NAMES))
.PHONY: fuzz fuzz-build fuzz-smoke fuzz-seeds fuzz-lib

# The instrumented library is built by a sub-make in its own directory.
fuzz-lib:
	@$(MAKE) --no-print-directory BUILD=$(FUZZ_BUILD) CC=$(FUZZ_CC) \
	  CFLAGS="$(FUZZ_FLAGS) -fsanitize=fuzzer-no-link" $(FUZZ_BUILD)/libshearwarp.a

# A target that tests a coordinator file (fuzz_hosts: hosts.c) is built with it.
FUZZ_COORD_hosts := coordinator/hosts.c
$(FUZZ_BUILD)/fuzz_%: tests/fuzz/fuzz_%.c $(wildcard tests/fuzz/*.h coordinator/*.c coordinator/*.h) fuzz-lib
	$(FUZZ_CC) $(SW_CFLAGS) $(CPPFLAGS) -Icoordinator $(FUZZ_FLAGS) -fsanitize=fuzzer -o $@ $< \
	  $(FUZZ_COORD_$*) $(FUZZ_BUILD)/libshearwarp.a $(PKG_LIBS) $(CLINICAL_LIBS) -lm -pthread

fuzz-build: $(FUZZ_BINS)

fuzz: fuzz-build
	@for t in $(FUZZ_NAMES); do \
	  mkdir -p $(FUZZ_BUILD)/corpus/$$t; \
	  echo "fuzz: $$t for $(FUZZ_SECONDS) s"; \
	  $(FUZZ_BUILD)/$$t -max_total_time=$(FUZZ_SECONDS) -timeout=10 -rss_limit_mb=2048 \
	    -print_final_stats=1 -artifact_prefix=$(FUZZ_BUILD)/$$t- \
	    $(FUZZ_BUILD)/corpus/$$t tests/fuzz/corpus/$$t \
	    > $(FUZZ_BUILD)/$$t.log 2>&1 || { tail -40 $(FUZZ_BUILD)/$$t.log; exit 1; }; \
	  grep -E "stat::number_of_executed_units|cov:" $(FUZZ_BUILD)/$$t.log | tail -2; \
	done

# A few seconds per target, when clang is there (it is part of the test run).
fuzz-smoke:
	@if command -v $(FUZZ_CC) >/dev/null 2>&1; then \
	  $(MAKE) --no-print-directory fuzz FUZZ_SECONDS=2; \
	else echo "fuzz: $(FUZZ_CC) not found, fuzz targets skipped"; fi

# Regenerates the committed seed corpora.
fuzz-seeds: $(LIB)
	$(CC) $(ALL_CFLAGS) -o $(BUILD)/fuzz-seeds tests/fuzz/seeds.c $(LIB) $(LDFLAGS) $(LDLIBS)
	$(BUILD)/fuzz-seeds

clean:
	rm -rf build bin

# make paper: the paper's experiments, measured and modelled (README, "The
# paper's experiments"); scripts/paper/run.sh says what it runs.
PAPER_MEASURE := $(BUILD)/paper/measure
$(PAPER_MEASURE): scripts/paper/measure.c tests/m4_paper.c tests/m4_paper.h $(LIB) $(FLAGS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(ALL_CFLAGS) -Itests -o $@ scripts/paper/measure.c tests/m4_paper.c $(LIB) $(LDFLAGS) $(LDLIBS)
.PHONY: paper
paper: $(PAPER_MEASURE) $(BINDIR)/coordinator
	MEASURE=$(PAPER_MEASURE) BIN=$(BINDIR) scripts/paper/run.sh
