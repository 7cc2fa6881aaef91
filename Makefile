# The two commands in the README are `make lab` and `make test`; both set up what they need.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
# Offscreen VTK without X: OSMesa from Debian's libosmesa6.
export VTK_DEFAULT_OPENGL_WINDOW ?= vtkOSOpenGLRenderWindow
# The read-only shared test data beside the repository, when it is there.
export VRMATH_DATA ?= $(abspath $(CURDIR)/../shared/data)
# 2 cores: one pytest worker each.
PYTEST_WORKERS ?= 2

.PHONY: setup lab test bench slides clean

setup:
	@bash tools/bootstrap.sh

lab: setup
	$(VENV)/bin/jupyter lab --notebook-dir=. $(if $(filter 0,$(shell id -u)),--allow-root) lectures/00_index.ipynb

test: setup
	$(PY) -m pytest -n $(PYTEST_WORKERS) -p no:cacheprovider

bench: setup
	$(PY) benchmarks/run_all.py

# Offline reveal.js decks of the lectures in slides/ (reveal.js, MathJax, require.js
# from local npm copies in slides/_vendor, fetched on the first run).
slides: setup
	$(PY) tools/build_slides.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
