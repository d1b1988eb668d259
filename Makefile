# feedload: install, test, sweep, bench. Every target installs what it needs first.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install test test-all sweep bench lint clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip -q
	$(BIN)/pip install -e '.[test]' -q
	@# compile the numba kernels once, here, so that no later command or test waits for it
	$(BIN)/python -m feedload point --train 45 --elev 30 --no-cache > /dev/null
	touch $(STAMP)

# every kind of test (physics, an SLSQP comparison, CLI, io, plots) but the long ones
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto -m "not slow"

# the whole suite: with the long SLSQP comparisons and refinement ladders (marked slow)
test-all: $(STAMP)
	$(BIN)/python -m pytest -q -n auto

sweep: $(STAMP)
	$(BIN)/feedload sweep configs/naval30.yaml -o feedload-out --overwrite --plots

bench: $(STAMP)
	$(BIN)/python bench/bench.py
	$(BIN)/python bench/targets.py
	$(BIN)/python bench/search_bench.py
	$(BIN)/python bench/heavy_bench.py
	$(BIN)/python bench/study_bench.py --coarse --variants 4 | tee bench/study_results.md

lint: $(STAMP)
	$(BIN)/ruff check feedload tests bench

clean:
	rm -rf $(VENV) feedload-out .pytest_cache .ruff_cache build *.egg-info
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
