# Quick start: `make run` (set up, build the FMUs, run Fig. 2) and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup fmus mpi run test test-slow test-avx2 fuzz bench hosts readmes clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

fmus: setup
	$(BIN)/drifters build

# the --mpi shards' tests: Open MPI from Debian's packages (as root, ~1 min) and mpi4py; where
# that is impossible the tests are skipped and say why
mpi: setup
	@command -v mpirun >/dev/null || { command -v apt-get >/dev/null && [ "$$(id -u)" = 0 ] && \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
		openmpi-bin libopenmpi-dev >/dev/null; } || echo "make mpi: no MPI installed (needs root and apt-get)"
	@command -v mpirun >/dev/null && $(BIN)/python -m pip install --quiet -e '.[test,mpi]' || true

run: fmus
	$(BIN)/drifters run examples/fig2.toml --out results/fig2
	@echo "drifters is installed in $(VENV): call it as $(BIN)/drifters, or activate the venv first (. $(BIN)/activate) and call drifters"

# on every core (pytest-xdist); worksteal keeps the few minute-long whole missions off the tail
test: fmus
	$(BIN)/python -m pytest -q -n auto --dist worksteal

# the whole long missions (-m slow: co-simulation against the reference, docs/agreement.md)
test-slow: fmus
	$(BIN)/python -m pytest -q -n 2 -m slow

# the tests that compare with records made on another machine (-m numerics), again with numpy's
# AVX-512 kernels switched off (what an AVX2-only CPU runs): they must hold on either
test-avx2: fmus
	NPY_DISABLE_CPU_FEATURES="$$($(BIN)/python tests/simd_features.py)" \
		$(BIN)/python -m pytest -q -n auto -m numerics

# thousands of generated hostile inputs (tests/test_fuzz.py; CI runs a small fixed set)
DRIFTERS_FUZZ ?= 1000
fuzz: fmus
	DRIFTERS_FUZZ=$(DRIFTERS_FUZZ) $(BIN)/python -m pytest -q -x tests/test_fuzz.py

bench: fmus
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/sweep_speedup.py
	$(BIN)/python benchmarks/floor_before_after.py
	$(BIN)/python benchmarks/shard_speedup.py
	$(BIN)/python benchmarks/shard_cost.py
	$(BIN)/python benchmarks/export_library_cost.py
	$(BIN)/python benchmarks/libcosim_cost.py
	$(BIN)/python benchmarks/plant_step_cost.py
	$(BIN)/python benchmarks/startup_cost.py

hosts: fmus  # exit sweeps in every host, ours vs pythonfmu's binary (docs/hosts.md; ~30 min)
	$(BIN)/python tests/host_exits.py --runs 24 c fmpy fmpy-ssp ecospy ecos libcosim nonumpy
	$(BIN)/python tests/host_exits.py --runs 24 --wheel-binary c fmpy fmpy-ssp ecospy ecos nonumpy
	$(BIN)/python tests/host_exits.py --runs 12 master

readmes: setup  # fmus/<block>/README.md, docs/mission_ranges.md (tests check they are current)
	$(BIN)/python -m orchestrator.fmu_readme
	$(BIN)/python -m orchestrator.mission_ranges

clean:
	rm -rf build results $(VENV)
