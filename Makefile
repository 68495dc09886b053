# Two entry points on a fresh machine: `make demo` (the main job) and `make test`.
# Both build .venv first; `make venv` does only that.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TORCH  ?= torch==2.13.0
TEST_WORKERS ?= $(shell echo $$(( $$(nproc) + 1 )))

.PHONY: venv demo test test-slow lint bench docs clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	# CPU build of PyTorch first (it lies on this machine's disk); a bare `torch`
	# requirement would otherwise pull a multi-GB CUDA build.
	$(BIN)/pip install --quiet $(TORCH)
	$(BIN)/pip install --quiet -e ".[dev,export,cluster,docs,geotiff]"
	touch $(STAMP)

demo: venv
	$(BIN)/auv3d demo --out results
	$(BIN)/auv3d reproduce --agents agents --out report

# numba's cache compiled first, one part per core (tests/warm_numba_cache.py); the docs
# build on the core whose part ends first (on a fresh clone the serial part takes ~70 s, the
# parallel one, nearly all of it the parallel step kernel, 80-100 s), warnings as errors: a docstring that no longer renders or a broken
# link or anchor fails `make test`. No --quiet: with it mkdocs 1.6 drops warnings before
# --strict counts them, and a broken build passes.
# Then the suite with one pytest-xdist worker more than the CPUs (TEST_WORKERS): the
# subprocess, signal and browser tests wait on other processes for a good part of their
# time, and a third worker fills it (2 cores, idle, numba's cache compiled: 164 s with 2
# workers, 128 s with 3, 126 s with 4; on a fresh clone, where compiling dominates, the
# difference is within the spread). Then the timing checks alone (marker `alone`).
# The 3D viewer's browser test drives Debian's chromium through Playwright: .ci/run installs
# chromium and sets CI (without it the test fails there); elsewhere it skips, saying so, until
# `apt-get install -y chromium`.
test: venv
	( $(BIN)/python tests/warm_numba_cache.py serial && \
	  NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site ) & pid=$$!; \
	  $(BIN)/python tests/warm_numba_cache.py parallel && wait $$pid
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) -m "not slow and not alone"
	sync  # the suite's written files flushed first: the timing checks want an idle machine
	$(BIN)/python -m pytest -q -m "alone and not slow"

test-slow: venv
	$(BIN)/python -m pytest -q -m slow

lint: venv
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

bench: venv
	$(BIN)/python benchmarks/bench_core.py

# The documentation site (open site/index.html).
docs: venv
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

clean:
	rm -rf $(VENV) site results report .pytest_cache .hypothesis
	find src -name '*.nbi' -o -name '*.nbc' | xargs rm -f  # numba caches (stale across edits)
