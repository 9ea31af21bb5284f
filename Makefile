# Two commands do everything on a fresh machine: `make demo` (the main job) and `make test`.
# Both install what they need on first use: the Debian packages of headless offscreen rendering
# (EGL and OSMesa), then a virtual environment with the CPU build of torch first (pip finds the
# local 2.13.0 wheel; asking for any other torch would pull a multi-GB CUDA build), then tipcue.

PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.tipcue-installed
SYSTEM_PACKAGES := libegl1 libopengl0 libgl1-mesa-dri libosmesa6

.PHONY: setup system-packages demo test test-fast bench docs clean clean-kernels

system-packages:
	@if command -v dpkg >/dev/null 2>&1; then \
	  missing=$$(for p in $(SYSTEM_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || echo $$p; done); \
	  if [ -n "$$missing" ]; then \
	    echo "Installing Debian packages for headless rendering:" $$missing; \
	    SUDO=; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	    $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	  fi; \
	else \
	  echo "warning: not a Debian system; rendering needs EGL or OSMesa ($(SYSTEM_PACKAGES) on Debian)"; \
	fi

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[test,render]"
	touch $(STAMP)

setup: system-packages $(STAMP)

demo: setup
	$(VENV)/bin/tipcue demo

# The whole suite (CI runs it), with its 15 slowest tests. `make test-fast`: the edit-test loop,
# without the tests marked slow (more than a few seconds each: training runs, worker processes, Ray).
test: setup
	$(PY) -m pytest -q --durations=15

test-fast: setup
	$(PY) -m pytest -q -m "not slow" --durations=10

bench: setup
	$(PY) bench/orbit_ephemeris.py
	$(PY) bench/attitude_throughput.py
	$(PY) bench/access_windows.py
	$(PY) bench/env_throughput.py
	$(PY) bench/render_fps.py

# The documentation site with the API reference, from docs/ and the docstrings: HTML in build/docs/
# (open build/docs/index.html). --strict: any warning, a broken link included, fails the build.
docs: setup
	$(VENV)/bin/mkdocs build --strict -f docs/api/mkdocs.yml

# numba caches each compiled kernel beside its source, keyed on that file alone: after editing a
# compiled module (tipcue/attitude/_kernels.py, say), a cached caller in another file
# (tipcue/env/_instants.py) may still hold the old callee and crash. This empties the cache.
clean-kernels:
	find tipcue -name '*.nbi' -delete -o -name '*.nbc' -delete

clean: clean-kernels
	rm -rf $(VENV) build dist .pytest_cache
