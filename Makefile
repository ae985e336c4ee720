# Two entry points: `make demo` (set up + run the main job) and `make test` (set up + lint + run the tests).
# Both create .venv on first use and are no-ops for set-up the second time (stamp file).
# `make lint` is ruff alone (configured in pyproject.toml: pyflakes, pycodestyle, import order, docstrings).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.exoframe-installed
PLUGIN_DIRS := $(patsubst %/pyproject.toml,%,$(wildcard plugins/*/pyproject.toml))
PYTEST_ARGS ?= -n 2 --durations=30
# the browser tests drive Debian's chromium (.ci/ensure-chromium.sh); Playwright never downloads one
export PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD := 1

.PHONY: setup demo lint test test-under-load test-dataset bench clean

$(STAMP): pyproject.toml $(wildcard plugins/*/pyproject.toml) Makefile .ci/ensure-chromium.sh .ci/ensure-stress-ng.sh .ci/apt-get.sh
	@bash .ci/ensure-python.sh "$(PYTHON)"
	@bash .ci/ensure-chromium.sh
	@bash .ci/ensure-stress-ng.sh
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip 'setuptools>=77'
	@# the 8 editable builds use this venv's setuptools: each one's isolated build env cost ~3 s (fresh clone: 101 -> 78 s)
	$(PY) -m pip install -q --no-build-isolation -e '.[test]' $(foreach p,$(PLUGIN_DIRS),-e $(p))
	@# compile the numba passes once, before pytest-xdist's workers and their commands each compile them at once
	$(PY) -m exoframe._kernels.warm
	@touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(VENV)/bin/exoframe run --profile profiles/demo.toml --duration 10 --clock sim --out runs/demo
	$(VENV)/bin/exoframe run --profile profiles/contact-demo.toml --duration 10 --clock sim --out runs/contact-demo

lint: setup
	$(VENV)/bin/ruff check .

test: setup
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q $(PYTEST_ARGS)

# make test three times in a row (ROUNDS=N) beside a 2-process CPU load (stress-ng --cpu 2, or Python busy loops)
test-under-load: setup
	@ROUNDS=$${ROUNDS:-3} MAKE="$(MAKE)" PYTHON="$(PYTHON)" bash .ci/test-under-load.sh

# LeRobot's own reader loads an export (tests/dataset): lerobot and torch live in .venv-lerobot only
# (.ci/ensure-lerobot.sh builds it once: ~5 min and 1.5 GB on this machine)
test-dataset: setup
	@bash .ci/ensure-lerobot.sh
	.venv-lerobot/bin/python -m pytest -q tests/dataset

bench: setup
	$(VENV)/bin/exoframe bench

clean:
	rm -rf $(VENV) .venv-lerobot runs
