# The user's interface: make setup | dataset | benchmark | tables | publish | test (| test-fast | lint)
# Every target installs what it needs on first use (system packages included).
PY       ?= python3
VENV     := .venv
BIN      := $(VENV)/bin
PYTHON   := $(BIN)/python
DATASET  ?= default
PROFILE  ?= default
STAMP    := $(VENV)/.installed
# Extra arguments, e.g. make dataset ARGS="--executor ray --address auto"
ARGS     ?=

.PHONY: setup dataset benchmark tables publish test test-fast fuzz test-cluster lint gradslam-env

setup: $(STAMP)

# open3d needs Debian's libusb-1.0-0 at import time; a new machine lacks it.
$(STAMP): pyproject.toml
	@if ! ldconfig -p | grep -q libusb-1.0.so.0; then \
	  echo "installing Debian package libusb-1.0-0 (needed by open3d)"; \
	  (apt-get install -y -qq libusb-1.0-0 || (apt-get update -qq && apt-get install -y -qq libusb-1.0-0)); \
	fi
	@test -x $(PYTHON) || $(PY) -m venv $(VENV)
	$(PYTHON) -m pip install -q --upgrade pip
	$(PYTHON) -m pip install -q -e ".[export]"
	@touch $(STAMP)

dataset: $(STAMP)
	$(PYTHON) -m generator build manifests/$(DATASET).toml --out data/$(DATASET) $(ARGS)

benchmark: $(STAMP)
	@test -f data/$(DATASET)/frames.csv || $(MAKE) dataset DATASET=$(DATASET)
	$(PYTHON) -m bench run data/$(DATASET) --profile $(PROFILE) --out results/$(DATASET) $(ARGS)

tables: $(STAMP)
	$(PYTHON) -m bench tables results --out results/README.md $(ARGS)

# Copy results/$(DATASET)/'s tables and CSVs (no renders) to docs/results/$(DATASET)-$(PROFILE)/, only from a run
# a clean commit made (and a clean checkout), then refresh README.md's Results from docs/results/default-default/.
publish: $(STAMP)
	$(PYTHON) -m bench.publish results/$(DATASET) --profile $(PROFILE) --out docs/results/$(DATASET)-$(PROFILE)
	$(PYTHON) docs/splice_results.py

# The whole suite: tests/ and every docstring example of the packages (pyproject's pytest options).
test: $(STAMP)
	$(PYTHON) -m pytest -q -m "not fuzz and not cluster" $(ARGS)

# The whole fuzz suite (docs/dataset.md, "Data safety"): mutated definitions and datasets at 3x the counts of
# make test, and kill -9 at random moments of builds and exports; prints its counts tables.
fuzz: $(STAMP)
	FUZZ_SCALE=3 $(PYTHON) -m pytest -q -s tests/fuzz $(ARGS)

# A build on a two-node Ray cluster started on this machine, a node and then the driver killed mid-build (minutes).
test-cluster: $(STAMP)
	$(PYTHON) -m pytest -q -m cluster $(ARGS)

# The edit loop: everything but the Blender renders and the slow tests.
test-fast: $(STAMP)
	$(PYTHON) -m pytest -q -m "not blender and not slow" $(ARGS)

# ruff (pyproject's [tool.ruff]): lint and import order; CI runs it before the suite.
lint: $(STAMP)
	$(BIN)/ruff check .

# gradslam 0.1.0 in a throwaway venv for the geometry track's side-by-side run (the default profile builds it too).
gradslam-env: $(STAMP)
	bash bench/protocol/gradslam_env.sh
