# Two commands do everything on a fresh machine: `make demo` (the main job) and `make test`.
# Both create the virtual environment on first use: the CPU build of torch first (pip finds the
# local 2.13.0 wheel; asking for any other torch would pull a multi-GB CUDA build), then tipcue.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.tipcue-installed

.PHONY: setup demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[test,render]"
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/tipcue demo

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) bench/orbit_ephemeris.py

clean:
	rm -rf $(VENV) build dist .pytest_cache
