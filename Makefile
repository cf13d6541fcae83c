# Quick start: `make run` (set up, build the FMUs, run Fig. 2) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup fmus run test bench readmes clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

fmus: setup
	$(BIN)/drifters build

run: fmus
	$(BIN)/drifters run examples/fig2.toml --out results/fig2

test: fmus
	$(BIN)/python -m pytest -q

bench: fmus
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/sweep_speedup.py
	$(BIN)/python benchmarks/floor_before_after.py

readmes: setup  # fmus/<block>/README.md from the built FMUs (a test checks they are current)
	$(BIN)/python -m orchestrator.fmu_readme

clean:
	rm -rf build results $(VENV)
