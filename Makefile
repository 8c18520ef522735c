# Two entry points do all set-up on a fresh machine (Python >= 3.11 as python3):
#   make paper  - install opnav; run the paper's method and oc-nav on the paper scenario, side by side
#   make test   - install opnav with the test and torch extras, run the whole test suite
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
CONTRIB := plugins-contrib/opnav-wallfollow

.PHONY: paper test

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.core: pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet -e .
	touch $@

# torch is pinned to the local CPU build and installed before anything that depends on it.
$(VENV)/.test: pyproject.toml $(CONTRIB)/pyproject.toml | $(BIN)/python
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e '.[test,torch,fast,gym,maps,report,ray]'
	$(BIN)/pip install --quiet -e $(CONTRIB)
	touch $@

# The paper's configuration and oc-nav side by side, each trained and deployed once.
paper: $(VENV)/.core
	$(BIN)/opnav compare paper oc-nav

LINTED := opnav tests plugins-contrib examples

test: $(VENV)/.test
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)
	$(BIN)/python -m pytest tests $(CONTRIB)/tests
