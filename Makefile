# Convenience targets; each is also a plain command in the README.
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: venv demo test lint format bench clean

$(VENV)/bin/python:
	python3 -m venv $(VENV)

venv: $(VENV)/bin/python
	$(VENV)/bin/pip install -q -e ".[dev]"

demo: venv
	MUJOCO_GL=egl $(VENV)/bin/rollwalk run hybrid-obstacle --video --out runs/demo

test: venv
	MUJOCO_GL=egl $(PY) -m pytest -q

lint: venv
	$(VENV)/bin/ruff check src tests benchmarks scripts
	$(VENV)/bin/ruff format --check src tests benchmarks scripts

format: venv
	$(VENV)/bin/ruff format src tests benchmarks scripts
	$(VENV)/bin/ruff check --fix src tests benchmarks scripts

bench: venv
	$(VENV)/bin/rollwalk bench

clean:
	rm -rf runs build dist *.egg-info .pytest_cache .ruff_cache
