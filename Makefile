# Every target is a thin call of the `apprentice` command or of pytest; `make setup` runs on demand.
VENV ?= .venv
BIN := $(VENV)/bin
PIP_LOCAL := $(if $(wildcard /opt/wheels),--find-links /opt/wheels)
EXTRAS ?= dev,sb3,video,parquet

.PHONY: setup train test test-all lint format bench clean report
CONFIG ?= configs/default.toml

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml constraints.txt
	python3 -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check $(PIP_LOCAL) -c constraints.txt -e '.[$(EXTRAS)]'
	touch $@

train: setup
	$(BIN)/apprentice train all --config $(CONFIG)

test: setup
	$(BIN)/pytest -q

test-all: setup
	$(BIN)/pytest -q -m ""

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: setup
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(VENV)/.bench-installed
	$(BIN)/python bench/run.py

$(VENV)/.bench-installed: $(VENV)/.installed
	$(BIN)/pip install --quiet --disable-pip-version-check $(PIP_LOCAL) -c constraints.txt -e '.[$(EXTRAS),bench]'
	touch $@

report: setup
	$(BIN)/apprentice report --run runs/default

clean:
	rm -rf $(VENV) .pytest_cache
