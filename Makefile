# The two commands in the README are `make lab` and `make test`; both set up what they need
# (tools/bootstrap.sh, with the extras each needs).
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
# Offscreen VTK without X: OSMesa from Debian's libosmesa6.
export VTK_DEFAULT_OPENGL_WINDOW ?= vtkOSOpenGLRenderWindow
# The read-only shared test data beside the repository, when it is there.
export VRMATH_DATA ?= $(abspath $(CURDIR)/../shared/data)
# 2 cores: one pytest worker each.
PYTEST_WORKERS ?= 2
# `make lab` opens the course in work/: the student's own copies (see tools/bootstrap.sh).
LAB_DIR ?= work
# `make release` writes the student course here (and RELEASE.tar.gz beside it).
RELEASE ?= dist/vrmath-course

.PHONY: setup lab test bench slides release lock clean

setup:
	@bash tools/bootstrap.sh course

lab: setup
	$(VENV)/bin/jupyter lab --notebook-dir=$(LAB_DIR) $(if $(filter 0,$(shell id -u)),--allow-root) $(LAB_DIR)/lectures/00_index.ipynb

test:
	@bash tools/bootstrap.sh test
	$(PY) -m pytest -n $(PYTEST_WORKERS) -p no:cacheprovider

bench:
	@bash tools/bootstrap.sh course,bench
	$(PY) benchmarks/run_all.py

# Offline reveal.js decks of the lectures in slides/ (reveal.js, MathJax, require.js
# from local npm copies in slides/_vendor, fetched with npm on the first run).
slides: setup
	$(PY) tools/build_slides.py

# The student course (lectures, exercises, vrmath, its install files, binder/, a README
# for students), never solutions/, the grading folder or a hidden test.
release:
	python3 tools/release.py $(RELEASE) --archive --force

# Pin the versions of a working environment (after `make test` passed in it).
lock:
	{ echo "# Versions the course was tested with (make lock; used by tools/bootstrap.sh"; \
	  echo "# and the student release's binder/postBuild as a pip constraints file)."; \
	  $(PY) -m pip freeze --exclude-editable | grep -v -i '^vrmath[= @]'; } > constraints.txt

clean:
	rm -rf $(VENV) build dist *.egg-info .pytest_cache
