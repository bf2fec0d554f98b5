# humanoid-hil — `make help` lists the targets.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
HIL    := $(VENV)/bin/hil
STAMP  := $(VENV)/.installed
# the native hardware side (native/, Rust + PyO3 built by maturin): rebuilt when a source changes
NATIVE_STAMP := $(VENV)/.native-installed
NATIVE_SOURCES := native/Cargo.toml native/pyproject.toml native/hw_native.pyi $(wildcard native/src/*.rs)
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export MKL_NUM_THREADS := 1

.DEFAULT_GOAL := help
.PHONY: help setup browser screenshot codecs demo test check lint format typecheck contracts unit bench profile experiments report socketcan-vm docker-image clean

help: ## List the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN{FS=":.*## "}{printf "  %-12s %s\n", $$1, $$2}'

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,cluster]'
	@touch $(STAMP)

$(NATIVE_STAMP): $(STAMP) $(NATIVE_SOURCES)
	$(PY) -m pip install --quiet ./native
	@touch $(NATIVE_STAMP)

setup: $(STAMP) $(NATIVE_STAMP) ## Create .venv and install the project, its native module and dev tools

browser: ## Headless Chromium for the web-viewer test (Debian's chromium via apt-get, as root; else it skips)
	@if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then \
	  echo "browser: $$(command -v chromium || command -v chromium-browser)"; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  export DEBIAN_FRONTEND=noninteractive; \
	  apt-get install -y -q chromium >/dev/null || { apt-get update -q && apt-get install -y -q chromium; } \
	    || echo "browser: apt-get could not install chromium: tests/integration/test_rerun_browser.py skips"; \
	else \
	  echo "browser: no chromium and not root with apt-get: tests/integration/test_rerun_browser.py skips"; \
	fi

screenshot: $(STAMP) $(NATIVE_STAMP) browser ## The README's picture docs/img/rerun-whole-body.png: the browser test's screenshot of a served whole-body run
	rm -f out/test-artifacts/rerun_web_viewer.png
	$(PY) -m pytest -q tests/integration/test_rerun_browser.py
	@mkdir -p docs/img
	cp out/test-artifacts/rerun_web_viewer.png docs/img/rerun-whole-body.png

codecs: $(STAMP) ## Regenerate bus/can/codec_generated.py from the DBC (after editing bus/can/protocol/*.dbc)
	$(PY) -m bus.can.codec_compile

demo: $(STAMP) $(NATIVE_STAMP) ## Run the default single-joint scenario (in-process, embedded defaults) and print a summary
	$(HIL) run configs/single_joint.yaml --runtime inprocess --duration 5 --seed 1 --out out/demo --rerun save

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

unit: $(STAMP) $(NATIVE_STAMP) ## The test suite only
	$(PY) -m pytest -q

test: browser socketcan-vm check unit ## Set up, run static checks and the whole test suite (with the browser and SocketCAN VM tests)

bench: $(STAMP) $(NATIVE_STAMP) ## Benchmarks (RTF, per-node cost, CAN, controller step) against the targets: prints and writes out/bench/bench.json
	$(HIL) bench --out out/bench

profile: $(STAMP) $(NATIVE_STAMP) ## Callgrind instructions per tick per node, single joint and whole body: writes out/profile/profile.json
	$(HIL) profile --out out/profile

experiments: $(STAMP) $(NATIVE_STAMP) ## The paper's experiments (bode, holding, identification of every joint, delay × placement)
	$(HIL) experiment bode --out out/bode
	$(HIL) experiment holding --out out/holding
	$(HIL) identify --robot coman --out out/identify
	$(HIL) experiment delay-placement --out out/delay_placement

REPORT_FIGURES := fig4a/bode.png fig4bc/holding.png fig4d.png fig4e.png fig4f.png fig5.png

report: $(STAMP) $(NATIVE_STAMP) ## The paper reproduced (hil report: out/report/report.md, .html) and the README's plots in docs/img/report
	$(HIL) report --out out/report
	@mkdir -p docs/img/report
	@for f in $(REPORT_FIGURES); do cp out/report/$$f docs/img/report/$$(basename $$f); done
	@echo "report: copied $(REPORT_FIGURES) to docs/img/report"

socketcan-vm: ## SocketCAN smoke-test VM in out/vm (qemu via apt-get as root, a Debian kernel unpacked, initramfs); tests/vm skip without it
	@sh tests/vm/prepare.sh out/vm

# the image every node runs: BASE_IMAGE=python:3.11-slim (a registry's) or hil-base:bookworm
# (built here from Debian's packages by docker/build_base.sh, the default: nothing is pulled)
BASE_IMAGE ?= hil-base:bookworm
docker-image: $(STAMP) $(NATIVE_STAMP) ## Docker image humanoid-hil:latest from a wheelhouse made here (base: BASE_IMAGE)
	@if [ "$(BASE_IMAGE)" = hil-base:bookworm ]; then sh docker/build_base.sh; fi
	PYTHON=$(PY) sh docker/wheelhouse.sh
	docker build -q --build-arg BASE_IMAGE=$(BASE_IMAGE) -f docker/Dockerfile -t humanoid-hil:latest .

clean: ## Remove the venv and outputs
	rm -rf $(VENV) out build native/target .mypy_cache .pytest_cache .ruff_cache
