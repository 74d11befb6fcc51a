# Every target is a thin call of the `apprentice` command or of pytest; `make setup` runs on demand.
VENV ?= .venv
BIN := $(VENV)/bin
PIP_LOCAL := $(if $(wildcard /opt/wheels),--find-links /opt/wheels)
EXTRAS ?= dev,sb3,video,parquet
# The installer: uv (from PyPI) installs the extras in about 10 s where pip takes about a minute. Where
# uv cannot be had or fails, plain pip does it; `make setup INSTALLER=pip` asks for pip. The venv starts
# without pip (ensurepip costs about 5 CPU-s) and uv installs pip beside the project; the pip install
# commands below first run ensurepip where the venv has no pip.
INSTALLER ?= uv
PIP := $(BIN)/pip install --quiet --disable-pip-version-check
ENSUREPIP := { [ -x $(BIN)/pip ] || $(BIN)/python -m ensurepip --default-pip >/dev/null; }
UV := $(or $(shell command -v uv 2>/dev/null),$(BIN)/uv)
# uv: the one on the PATH, else put into the venv in seconds by the system's pip where it has one (pip
# ≥ 22.3 installs into another Python), else by the venv's own.
GET_UV := python3 -m pip --python $(BIN)/python install --quiet --disable-pip-version-check uv \
	>/dev/null 2>&1 || { $(ENSUREPIP) && $(PIP) uv >/dev/null 2>&1; }
# Python keeps the bytecode it compiles (its default) even where the environment says not to: with
# PYTHONDONTWRITEBYTECODE set, every new interpreter (each test that starts the `apprentice` command,
# each worker process) would compile torch, pandas and the project from source again, seconds each.
unexport PYTHONDONTWRITEBYTECODE
# Workers of `make test` (pytest-xdist): `auto` is one per core; TEST_JOBS=0 runs in one process. Each
# worker is a process (libsumo allows one simulation per process) and takes whole test modules
# (loadscope), so a module's fixtures are built once, in one worker.
TEST_JOBS ?= auto

.PHONY: setup train test test-all lint format bench clean report
# `make train`: a road family (configs/family_rules.toml, into runs/family_rules/); the shipped single road
# is `make train CONFIG=configs/shipped.toml` (runs/shipped/). Each shipped config's [run] name is its stem.
CONFIG ?= configs/family_rules.toml
RUN ?= runs/$(basename $(notdir $(CONFIG)))

setup: $(VENV)/.installed

# $(call install,ARGS): install ARGS into the venv with the pins, by uv where it can be had, else pip.
# pip compiles every installed module's bytecode; uv leaves that to the first import (see above).
define install
	if [ "$(INSTALLER)" = uv ] && { [ -x "$(UV)" ] || $(GET_UV); } && "$(UV)" pip install --quiet \
		--python $(BIN)/python $(PIP_LOCAL) -c constraints.txt pip $(1); \
	then :; else $(ENSUREPIP) && $(PIP) $(PIP_LOCAL) -c constraints.txt $(1); fi
endef

$(VENV)/.installed: pyproject.toml constraints.txt
	python3 -m venv --without-pip $(VENV)
	$(call install,-e '.[$(EXTRAS)]')
	touch $@

train: setup
	$(BIN)/apprentice train all --config $(CONFIG)

test: setup
	$(BIN)/pytest -q -n $(TEST_JOBS) --dist loadscope

test-all: setup
	$(BIN)/pytest -q -n $(TEST_JOBS) --dist loadscope -m ""

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: setup
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(VENV)/.bench-installed
	$(BIN)/python bench/run.py

# The bench's extras as a variable: a comma written inside `$(call ...)` would split its argument.
BENCH_EXTRAS := $(EXTRAS),bench
$(VENV)/.bench-installed: $(VENV)/.installed
	$(call install,-e '.[$(BENCH_EXTRAS)]')
	touch $@

report: setup
	$(BIN)/apprentice report --run $(RUN)

clean:
	rm -rf $(VENV) .pytest_cache
