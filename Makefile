# Fresh-machine entry points: `make demo` (set up + main job) and `make test` (set up + tests).
VENV ?= .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl

.PHONY: setup demo test lint bench

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	bash scripts/setup.sh $(VENV)
	touch $@

setup: $(VENV)/.installed

demo: setup
	$(VENV)/bin/raps demo

test: setup
	$(PY) -m pytest -q -n auto --dist loadgroup --durations=25

lint: setup
	$(VENV)/bin/ruff check raps tests && $(VENV)/bin/ruff format --check raps tests

test-slow: setup
	$(PY) -m pytest -q -m slow --durations=10

bench: setup
	$(VENV)/bin/raps bench all --record docs/benchmarks.md
