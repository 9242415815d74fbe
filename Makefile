# rsrl: the pipeline is  registry -> runs (data/*.parquet) -> notebooks -> reports/*.html
.DEFAULT_GOAL := help
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
INSTALLED := $(VENV)/.installed

.PHONY: help install test lint format bench clean

help: ## list the targets
	@grep -hE '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | \
		awk 'BEGIN {FS = ":.*?## "}; {printf "  %-10s %s\n", $$1, $$2}'

$(INSTALLED): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,dask]'
	touch $@

install: $(INSTALLED) ## create .venv/ and install rsrl (editable) with its dev extras
	@echo "rsrl installed in $(VENV)/"

lint: $(INSTALLED) ## ruff lint and format check
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(INSTALLED) ## ruff format and safe fixes
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

test: lint ## lint, then the test suite
	$(BIN)/pytest -q

bench: $(INSTALLED) ## benchmarks: engine speed and memory (prints figures)
	$(BIN)/python benchmarks/bench_engine.py

clean: ## remove the environment, caches and build files (keeps data/ and reports/)
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
