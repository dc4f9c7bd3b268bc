# The README's two set-up commands:
#   make run                 # creates .venv, installs the lab, starts it on its default scenario
#   make test                # installs the test, distributed and media extras (and Debian's chromium and tini), runs `make check` and the suite
# `make check` alone runs the lint, format and type checks; `make test-fast` runs them and the fast
# tier, the tests without a browser or long waits (the markers are set in tests/conftest.py).
# `make test` runs in stages, each failing the run: the checks, the fast tier, then the rest (the
# browser tests beside the other slow ones, then the tests that load both cores, alone).
# Pass options through ARGS:  make run ARGS="--port 9000"   make test ARGS="-q tests/test_params.py"
#
# Why a virtual environment: current distributions (Debian 12, Ubuntu 23.04+, Fedora 38+) refuse
# `pip install` into the system Python (PEP 668, "externally-managed-environment").
# Why stamps and --no-build-isolation: pip's build isolation downloads the build backend on every
# install. The backend is installed into .venv once; the package is reinstalled only when
# pyproject.toml is newer than its stamp. So once installed, both commands work offline.

PYTHON ?= python3
VENV ?= .venv
ARGS ?=

PY := $(VENV)/bin/python
PIP := $(PY) -m pip --disable-pip-version-check
# pyproject.toml's [build-system] requires (tests/test_make.py keeps the two equal)
BUILD_REQUIRES := "setuptools>=68" "wheel"
CHROMIUM := /usr/bin/chromium
# tini: the Docker image's PID 1; tests/test_docker_commands.py runs the image's ENTRYPOINT with it.
TINI := /usr/bin/tini

# The fast tier's marker expression; the last stage of `make test` is its complement.
FAST_TIER := not browser and not slow
# numba keeps compiled kernels in .numba_cache, not in __pycache__ beside the sources.
PYTEST := NUMBA_CACHE_DIR="$${NUMBA_CACHE_DIR:-$(CURDIR)/.numba_cache}" $(PY) -m pytest
# pytest's status 5, no test selected, passes a stage of `make test`: ARGS may name tests of one tier only.
NONE_SELECTED_OK := || [ $$? -eq 5 ]
# The rest of the suite: most of its tests wait on a browser, a server or a subprocess, so the
# browser tests run beside the other slow ones, in a second pytest (its report is printed when both
# are done); then the tests marked `alone`, which load both cores themselves, by themselves.
BESIDE := not ($(FAST_TIER)) and not alone
BROWSER_LOG := $(VENV)/.browser-tests.log

.PHONY: run test test-fast check

# A lab that exits non-zero makes make exit 2 (GNU make cannot pass a recipe's status on); its
# "Error N" line gives the lab's status N, and .venv/bin/wmr-lab returns it directly.
run: $(VENV)/.installed
	$(VENV)/bin/wmr-lab $(ARGS)

# The checks come before Chromium's and tini's installs, so a lint error fails in seconds.
test: $(VENV)/.installed-test check $(CHROMIUM) $(TINI)
	$(PYTEST) -m "$(FAST_TIER)" $(ARGS) $(NONE_SELECTED_OK)
	failed=0; \
	$(PYTEST) -m "$(BESIDE) and browser" -o cache_dir=$(VENV)/.pytest-browser $(ARGS) >$(BROWSER_LOG) 2>&1 & browser=$$!; \
	$(PYTEST) -m "$(BESIDE) and not browser" $(ARGS) $(NONE_SELECTED_OK) || failed=1; \
	wait $$browser $(NONE_SELECTED_OK) || failed=1; \
	cat $(BROWSER_LOG); exit $$failed
	$(PYTEST) -m "alone" $(ARGS) $(NONE_SELECTED_OK)

test-fast: $(VENV)/.installed-test check
	$(PYTEST) -m "$(FAST_TIER)" $(ARGS)

# The static checks that `make test` (and so CI) runs before the suite: ruff's lint and format
# checks and mypy, all configured in pyproject.toml ([tool.ruff], [tool.mypy]).
check: $(VENV)/.installed-test
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

$(PY):
	$(PYTHON) -m venv $(VENV) || { rm -rf $(VENV); \
	  echo "make: '$(PYTHON) -m venv' failed; on Debian or Ubuntu: sudo apt-get install python3-venv" >&2; exit 1; }

$(VENV)/.build-backend: | $(PY)
	$(PIP) install -q $(BUILD_REQUIRES)
	touch $@

$(VENV)/.installed: pyproject.toml $(VENV)/.build-backend
	$(PIP) install -q --no-build-isolation -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml $(VENV)/.build-backend
	$(PIP) install -q --no-build-isolation -e ".[test,distributed,media]"
	touch $@ $(VENV)/.installed

# The browser tests drive Debian's Chromium; playwright's own browser download is never used.
$(CHROMIUM):
	@if command -v apt-get >/dev/null; then \
	  echo "installing Debian's chromium for the browser tests"; \
	  SUDO=""; [ "$$(id -u)" -eq 0 ] || SUDO="sudo"; \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium >/dev/null; \
	else \
	  echo "make: no apt-get; install Chromium as $(CHROMIUM) to run the browser tests" >&2; \
	fi

$(TINI):
	@if command -v apt-get >/dev/null; then \
	  echo "installing Debian's tini for the container tests"; \
	  SUDO=""; [ "$$(id -u)" -eq 0 ] || SUDO="sudo"; \
	  $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq tini >/dev/null 2>&1 || \
	    { $$SUDO apt-get update -qq && $$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq tini >/dev/null; }; \
	else \
	  echo "make: no apt-get; install tini as $(TINI) to run the container's PID 1 tests" >&2; \
	fi
