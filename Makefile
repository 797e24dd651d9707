# Quick start: `make demo` (set up, then run the main job) and `make test` (set up, run all tests).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench setup clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test,validate,viewer,cueing,dask,optimize]"
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(PY) -m pp3rss report --robot src/pp3rss/data/example_rig_drives.toml --out report

# -n: the tests in parallel processes, one per core (at most 4: each compiles the numba kernels it
# uses on a cold cache); --dist loadscope keeps a module in one process, so that its
# module-scoped fixtures (a Dask cluster, the browser, reference runs) are built once
test: $(STAMP)
	$(PY) -m pytest -q -n auto --maxprocesses=4 --dist loadscope

bench: $(STAMP)
	$(PY) benchmarks/bench.py

clean:
	rm -rf $(VENV) report .pytest_cache
