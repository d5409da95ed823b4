# Two entry points for a fresh Debian 12 machine (as root):
#   make run    the main job (writes its figures under out/)
#   make test   all tests: ctest, lint (ruff, mypy) and pytest
# Everything else is set up on the way and not redone when nothing changed.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
DEPS := $(VENV)/.deps-installed
INSTALLED := $(VENV)/.commfield-installed
# One build tree for the Python module, the C++ tests and the benchmark: the core is
# compiled once (the editable install builds every target; ctest runs in the same tree).
BUILD_DIR := build/py
SOURCES := $(shell find cpp bindings python -type f \( -name '*.cpp' -o -name '*.hpp' -o -name '*.pyi' \) 2>/dev/null) \
           CMakeLists.txt pyproject.toml
OUT ?= out

.PHONY: run test setup cpp-tests sanitize bench figures clean

run: $(INSTALLED)
	$(VENV)/bin/commfield run --out $(OUT)/paper

test: $(INSTALLED) cpp-tests
	bash scripts/test.sh

setup: $(INSTALLED)

$(DEPS): scripts/bootstrap.sh requirements-dev.txt
	bash scripts/bootstrap.sh
	touch $@

# Editable install: Python sources are live, the compiled module is rebuilt when C++ changes.
# The same build compiles the C++ tests (COMMFIELD_TESTS); `make bench` adds the benchmark.
TEST_SOURCES := $(shell find tests/cpp bench -type f \( -name '*.cpp' -o -name '*.hpp' \) 2>/dev/null)
$(INSTALLED): $(DEPS) $(SOURCES) $(TEST_SOURCES)
	mkdir -p build && flock build/.lock $(PY) -m pip install -q --no-build-isolation --no-deps \
	  -Cbuild-dir=$(BUILD_DIR) -Ccmake.define.COMMFIELD_TESTS=ON -e .
	touch $@

cpp-tests: $(INSTALLED)

# AddressSanitizer + UBSan over the whole suite (C++ tests and the Python module).
sanitize: $(DEPS)
	bash scripts/sanitize.sh

# One table of every work item against its alternative, written to bench/RESULTS.md
# (bench/bench_all.py; about 15 minutes on 2 cores). `make bench BENCH_ARGS=--quick`: a
# smoke run, written under out/bench/.
BENCH_ARGS ?=
bench: $(INSTALLED)
	flock build/.lock bash -c '$(VENV)/bin/cmake -S . -B $(BUILD_DIR) -DCOMMFIELD_BENCH=ON >/dev/null && \
	  $(VENV)/bin/cmake --build $(BUILD_DIR) --target commfield_bench'
	$(PY) bench/bench_all.py $(BENCH_ARGS)

# Everything the README shows, from commfield's own output (scripts/readme_figures.sh says
# what it runs; `bash scripts/readme_figures.sh --quick` tries it on 3-seed sweeps).
figures: $(INSTALLED)
	bash scripts/readme_figures.sh

clean:
	rm -rf build $(VENV) out
