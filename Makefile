# Quick start: `make demo` (set up, then run the main job) and `make test` (set up, run all tests).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
DOCS_STAMP := $(VENV)/.installed-docs

.PHONY: demo test bench docs setup clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test,validate,viewer,cueing,dask,optimize,serve]"
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(PY) -m pp3rss report --robot src/pp3rss/data/example_rig_drives.toml --out report

# -n: the tests in parallel processes, one per core (at most 4: each compiles the numba kernels it
# uses on a cold cache); --dist loadscope keeps a module in one process, so that its
# module-scoped fixtures (a Dask cluster, the browser, reference runs) are built once
test: $(STAMP)
	$(PY) -m pytest -q -n auto --maxprocesses=4 --dist loadscope

# the documentation site in site/ (mkdocs.yml; warnings are errors): executes every tutorial,
# then checks the built pages' internal links and that nothing is fetched from the network
$(DOCS_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e ".[docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict --clean
	$(PY) docs/hooks/check_site.py site

bench: $(STAMP)
	$(PY) benchmarks/bench.py

clean:
	rm -rf $(VENV) report site .pytest_cache
