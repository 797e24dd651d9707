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

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) benchmarks/bench.py

clean:
	rm -rf $(VENV) report .pytest_cache
