# Two commands do all the set-up: `make run` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# BLAS threads: set by the tools package itself (tools/__init__.py), for every command below.

.PHONY: run test bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,native]'
	touch $(STAMP)

# The fixed-point cycle, the plant emulator's hot path and can_io's lock-step hot path compiled by mypyc from their sources
# into build/native (tools/native/build.py, one manifest per package); a package runs its
# sources instead whenever its build does not match them. The build's inputs come from the
# group declarations (tools/native/groups.py) and the modules' imports.
NATIVE_SOURCES := $(shell LADDER_INTERPRETED=1 $(PYTHON) -m tools.native.build --sources)
NATIVE := build/native/firmware_ref/fixed/native.json build/native/plant_emulator/native.json build/native/can_io/native.json
$(NATIVE) &: $(STAMP) $(NATIVE_SOURCES)
	LADDER_INTERPRETED=1 $(BIN)/python -m tools.native.build

run: $(NATIVE)
	$(BIN)/ladder run

# The suite on every core (pytest-xdist); the tiers below run their own markers.
test: $(NATIVE)
	$(BIN)/python -m pytest -q -rs -n auto -m "not vcan and not browser and not pil"

# Real-SocketCAN tier (tests/vcan) on vcan0: this kernel's if it can have one, else a
# QEMU VM booted once through virtme-ng (docs/vcan.md). Options: VCAN_ARGS="--cpus 2 -- -k candump".
.PHONY: test-vcan
test-vcan: $(NATIVE)
	$(BIN)/python -m tools.vcan $(VCAN_ARGS)

# Browser tier (tests/browser): HTML pages rendered by headless Chromium, checked for external
# references, cut-off lines, undecoded images and console errors. browser-deps installs Debian's
# chromium and chromium-driver (apt-get, as root; a no-op when present); test-browser runs it too.
.PHONY: browser-deps test-browser
browser-deps:
	bash tools/browser/install.sh

test-browser: $(NATIVE)
	$(BIN)/python -m tools.browser $(BROWSER_ARGS)

# Processor-in-the-loop tier (tests/pil): the C twin built for an ARM Cortex-M4 (arm-none-eabi-gcc,
# picolibc) passes every controller vector under QEMU (MPS2 AN386, semihosting; docs/pil.md).
# tools/pil/install.sh installs the Debian packages (as root, a no-op when present). PIL_ARGS="-- -k bench".
.PHONY: test-pil
test-pil: $(NATIVE)
	$(BIN)/python -m tools.pil $(PIL_ARGS)

bench: $(NATIVE)
	$(BIN)/ladder bench

# The identified parameter files of campaigns/acceptance_identified.toml, campaigns/identified/stiffness_*.toml
# (tools/campaign/identified.py): each stiffness case's emulated ladder recorded in the ECU's identification
# mode (lock-step `ladder hil --mode identify`, 53.2/40/30 m, empty and full, candump traces), then
# `ladder identify` on its six traces. Deterministic (the same traces' sha256, the same files); about
# 1 min (interpreted, one core). IDENTIFIED_ARGS="--traces DIR" keeps the traces.
.PHONY: identified
identified: $(NATIVE)
	$(BIN)/python -m tools.campaign.identified $(IDENTIFIED_ARGS)

# Branch coverage of the C twin by the controller vectors alone (gcc --coverage, gcovr; docs/vectors.md):
# prints the figures and the branches not taken, fails below 100 % of the reachable branches.
.PHONY: coverage
coverage: $(NATIVE)
	$(BIN)/ladder vectors coverage --build-dir build/coverage

# Mutation check of the C twin by the controller vectors alone (docs/vectors.md): each mutant of
# tools/vectors/mutants.toml built alone and verified against the committed reference vectors
# (MUTATION_ARGS="--vectors DIR --mutant ID"); prints the table and the score, fails when a
# mutant not listed equivalent survives.
.PHONY: mutation
mutation: $(NATIVE)
	$(BIN)/ladder vectors mutation --build-dir build/mutation $(MUTATION_ARGS)

clean:
	LADDER_INTERPRETED=1 $(PYTHON) -m tools.native.build --clean
	rm -rf $(VENV) out build *.egg-info
