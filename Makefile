# sedtrans: build the patched LIGGGHTS engine, the column solver library and
# the Python environment; run the tests and the demo.  See README.md.
#
#   make          build/liggghts, build/librans_column.so, .venv (incremental)
#   make test     the whole test suite (pytest)
#   make demo     the main job on its default scene
#   make bench    the benchmark (hours: cost, knobs at the paper's size, scaling, Yade; not a
#                 test): tools/bench.py; tables in bench/results/ (committed)
#   make bench-quick  cost, and the knobs that move the wall time most on small boxes:
#                 bench/results/cost-quick.json, knobs-quick.json
#   make stress   the stability map (every corner case in a small box; resumable):
#                 tools/stress.py into stress/out/, its table copied to docs/stress.csv
#   make docs     the docs' generated tables (tools/gendocs.py)
#   make clean    remove build outputs (keeps the verified source in downloads/)
#   make distclean  also remove .venv and downloads/

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := all

BUILD     := build
DOWNLOADS := downloads
TREE      := $(BUILD)/liggghts-src
CMAKEDIR  := $(BUILD)/liggghts-cmake
VENV      := .venv
PY        := $(VENV)/bin/python
PATCHDIR  := liggghts-src-patch
PATCHES   := $(sort $(wildcard $(PATCHDIR)/patches/*.patch))
FIXDIR    := fix_rans_column
FIX_SRCS  := $(filter-out %capi.cpp %capi.h,$(wildcard $(FIXDIR)/*.cpp $(FIXDIR)/*.h))
JOBS      ?= $(shell nproc 2>/dev/null || echo 2)

# LIGGGHTS's own optimisation flags, in C++17.  -Wno-class-memaccess silences
# ~600 identical notes about memset on LIGGGHTS's container classes (benign);
# every other warning stays visible.
LIGGGHTS_CXXFLAGS := -O2 -funroll-loops -fstrict-aliasing -fPIC -std=c++17 -Wall -Wno-class-memaccess
SOLVER_CXXFLAGS   := -O2 -std=c++17 -Wall -Wextra -fPIC

.PHONY: all engine test demo bench bench-quick stress clean distclean FORCE

all: engine $(BUILD)/librans_column.so $(VENV)/.installed

$(BUILD)/.sysdeps: $(PATCHDIR)/sysdeps.sh
	@mkdir -p $(BUILD)
	$(PATCHDIR)/sysdeps.sh
	@touch $@

# Unpacked and patched upstream tree; redone when a patch or the scripts change.
# The engine build directory goes with it: tar restores upstream mtimes, so a file
# whose patch was dropped would look older than its stale object.
$(TREE)/.prepared: $(PATCHES) $(PATCHDIR)/fetch.sh $(PATCHDIR)/prepare.sh | $(BUILD)/.sysdeps
	$(PATCHDIR)/fetch.sh $(DOWNLOADS)
	$(PATCHDIR)/prepare.sh unpack $(DOWNLOADS) $(TREE)
	rm -rf $(CMAKEDIR)
	@touch $@

# The list of fix sources linked into the tree; rewritten only when it changes,
# so that CMake re-globs the sources exactly when a file is added or removed.
$(BUILD)/fix-files.list: FORCE | $(BUILD)/.sysdeps
	@echo "$(notdir $(FIX_SRCS))" | cmp -s - $@ || echo "$(notdir $(FIX_SRCS))" > $@

$(CMAKEDIR)/build.ninja: $(TREE)/.prepared $(BUILD)/fix-files.list
	$(PATCHDIR)/prepare.sh link $(FIXDIR) $(TREE)
	cmake -S $(TREE)/src -B $(CMAKEDIR) -G Ninja -DCMAKE_BUILD_TYPE=None \
	  -DCMAKE_C_COMPILER=mpicc -DCMAKE_CXX_COMPILER=mpicxx \
	  -DCMAKE_CXX_FLAGS="$(LIGGGHTS_CXXFLAGS)" > $(BUILD)/cmake-configure.log \
	  || { cat $(BUILD)/cmake-configure.log; exit 1; }

# Ninja decides what is out of date (a no-op build takes well under a second).
engine: $(CMAKEDIR)/build.ninja
	$(PATCHDIR)/prepare.sh link $(FIXDIR) $(TREE)
	@ninja -C $(CMAKEDIR) -j $(JOBS) liggghts_bin | grep -v '^ninja: no work to do' || true
	@test -x $(CMAKEDIR)/liggghts || { echo "error: LIGGGHTS build failed"; exit 1; }
	@ln -sfn liggghts-cmake/liggghts $(BUILD)/liggghts

# the solver library: every rans_column_*.cpp (the pure solver and its C API; sedtrans.paths.solver_sources
# uses the same pattern for a build without make)
SOLVER_LIB_SRCS := $(sort $(wildcard $(FIXDIR)/rans_column_*.cpp))
$(BUILD)/librans_column.so: $(SOLVER_LIB_SRCS) $(SOLVER_LIB_SRCS:.cpp=.h) | $(BUILD)/.sysdeps
	g++ $(SOLVER_CXXFLAGS) -shared -o $@ $(SOLVER_LIB_SRCS)

$(VENV)/.installed: python/pyproject.toml | $(BUILD)/.sysdeps
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e 'python[test]'
	@touch $@

test: all
	$(PY) -m pytest tests

demo: all
	$(PY) -m sedtrans.demo

# The benchmark (tools/bench.py), from a copy of the engine so that a rebuild cannot
# interrupt it.  Each step writes its table to bench/results/<name>.json (committed: the
# documentation's tables are rendered from them) and its whole record and figures to
# bench/out/; runs are cached in bench/cache (both git-ignored).
BENCH = SEDTRANS_LIGGGHTS=$(abspath $(BUILD))/liggghts-bench $(PY) tools/bench.py
bench: all
	cp -L $(BUILD)/liggghts $(BUILD)/liggghts-bench
	$(BENCH) cost
	$(BENCH) knobs
	$(BENCH) scaling
	$(BENCH) peer

bench-quick: all
	cp -L $(BUILD)/liggghts $(BUILD)/liggghts-bench
	$(BENCH) cost --steps 1000 --repeats 1 --name cost-quick
	$(BENCH) knobs --quick --reference bedload --reference saltation --window 150,350 --knobs '$(QUICK_KNOBS)'

# bench-quick's knobs: the skips with the largest effect on the wall time
QUICK_KNOBS = {"steps_per_contact": [25.0, 50.0, 15.0], "fluid_hold": [1, 10], "frozen_depth": [6.0]}

# The reproduction campaign of issue 10 (python/sedtrans/reproduce.py): the sweeps of
# reproduce/quick (about half an hour on 2 cores) or reproduce/full (the paper's size, ~6 h),
# resumable, the estimated run time printed first; then REPRODUCTION.md and its figures.
# Each finished sweep is archived in reproduce/store/<campaign> (committed: a fresh clone
# resumes from it and regenerates the report); reproduce-report remakes REPRODUCTION.md and
# its figures from the default store (sedtrans.paper.default_store: that archive) without a
# run or a build of the engine.
.PHONY: reproduce-quick reproduce reproduce-report
reproduce-quick: all
	$(PY) -m sedtrans.reproduce quick

reproduce: all
	$(PY) -m sedtrans.reproduce full

reproduce-report: $(VENV)/.installed
	$(PY) -m sedtrans.reproduce report

# The stability map (tools/stress.py): every corner case in small boxes, resumable, into
# stress/out/ (git-ignored); the table and the map it writes are copied to docs/stress.csv
# and docs/stress_map.png (committed: the map's data and picture).  Run from a copy of the
# engine, so that a rebuild during the campaign does not interrupt it.
stress: all
	cp -L $(BUILD)/liggghts $(BUILD)/liggghts-stress
	SEDTRANS_LIGGGHTS=$(abspath $(BUILD))/liggghts-stress $(PY) tools/stress.py run --docs docs

clean:
	rm -rf $(BUILD)

distclean: clean
	rm -rf $(VENV) $(DOWNLOADS)

FORCE:

# The docs' generated tables (README.md, docs/*.md), from the code and bench/results/*.json;
# tests/test_docs.py fails while one is stale.
.PHONY: docs
docs: $(VENV)/.installed
	$(PY) tools/gendocs.py
