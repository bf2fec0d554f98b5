# humanoid-hil — `make help` lists the targets.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
HIL    := $(VENV)/bin/hil
STAMP  := $(VENV)/.installed
# the native hardware side (native/, Rust + PyO3 built by maturin): rebuilt when a source changes
NATIVE_STAMP := $(VENV)/.native-installed
NATIVE_SOURCES := native/Cargo.toml native/pyproject.toml native/hw_native.pyi $(wildcard native/src/*.rs)
# The compiled tree (hil/compiled.py): `make fast` builds it; FAST=1 runs demo/unit/bench on it.
COMPILED := build/compiled
COMPILED_STAMP := $(COMPILED)/hil-compiled-manifest.json
SOURCES := $(shell find bus plant boards pc_controller hil -type f ! -name '*.pyc' 2>/dev/null)
ifeq ($(FAST),1)
RUN := PYTHONSAFEPATH=1 PYTHONPATH=$(abspath $(COMPILED))
FAST_DEP := $(COMPILED_STAMP)
endif
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.DEFAULT_GOAL := help
.PHONY: help setup codecs fast demo test check lint format typecheck contracts unit bench experiments clean

help: ## List the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN{FS=":.*## "}{printf "  %-12s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

$(NATIVE_STAMP): $(STAMP) $(NATIVE_SOURCES)
	$(PY) -m pip install --quiet ./native
	@touch $(NATIVE_STAMP)

setup: $(STAMP) $(NATIVE_STAMP) ## Create .venv and install the project, its native module and dev tools

codecs: $(STAMP) ## Regenerate bus/codec_generated.py from the DBC (after editing bus/protocol/*.dbc)
	$(PY) -m bus.codec_compile

$(COMPILED_STAMP): $(STAMP) $(NATIVE_STAMP) $(SOURCES)
	$(HIL) compile --out $(COMPILED)

fast: $(COMPILED_STAMP) ## Build the compiled tree (mypyc, needs a C compiler); FAST=1 runs demo/unit on it

demo: $(STAMP) $(NATIVE_STAMP) $(FAST_DEP) ## Run the default single-joint scenario (in-process, embedded defaults) and print a summary
	$(RUN) $(HIL) run configs/single_joint.yaml --runtime inprocess --duration 5 --seed 1 --out out/demo --rerun save

lint: $(STAMP) ## ruff lint and format check
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: $(STAMP) ## Apply ruff formatting and safe fixes
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

typecheck: $(STAMP) $(NATIVE_STAMP) ## mypy on the packages
	$(VENV)/bin/mypy

contracts: $(STAMP) ## import-linter: the layering contract of ARCHITECTURE.md §1
	$(VENV)/bin/lint-imports

check: lint typecheck contracts ## All static checks

unit: $(STAMP) $(NATIVE_STAMP) $(FAST_DEP) ## The test suite only
	$(RUN) $(PY) -m pytest -q

test: check unit ## Set up, run static checks and the whole test suite

bench: $(STAMP) $(NATIVE_STAMP) ## Benchmarks, pure and compiled builds side by side: prints and writes out/bench/bench.json
	-@$(MAKE) --no-print-directory fast || echo "bench: no compiled tree (see above); measuring the pure build only"
	$(HIL) bench --out out/bench

experiments: $(STAMP) $(NATIVE_STAMP) ## The paper's single-joint experiments (bode, holding, identification)
	$(HIL) experiment bode --out out/bode
	$(HIL) experiment holding --out out/holding
	$(HIL) identify --out out/identify

clean: ## Remove the venv and outputs
	rm -rf $(VENV) out build .mypy_cache .pytest_cache .ruff_cache
