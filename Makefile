# Quick start: `make demo` (set up, then run the main job) and `make test` (set up, run all tests).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench setup kernels clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test,validate,viewer,cueing,dask,optimize]"
	touch $(STAMP)

setup: $(STAMP)

# the batch kernels compiled ahead of time (pp3rss.fast.aot: no numba import at a command's
# start-up); ~50 s when the sources changed, nothing otherwise; without a C compiler the JIT
# kernels are used and this says why
kernels: $(STAMP)
	-$(PY) -m pp3rss.fast

demo: kernels
	$(PY) -m pp3rss report --robot src/pp3rss/data/example_rig_drives.toml --out report

test: kernels
	$(PY) -m pytest -q

bench: kernels
	$(PY) benchmarks/bench.py

clean:
	rm -rf $(VENV) report .pytest_cache
