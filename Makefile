# rsrl: the pipeline is  registry -> runs (data/*.parquet) -> notebooks -> reports/*.html
.DEFAULT_GOAL := help
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
INSTALLED := $(VENV)/.installed
LAB := $(VENV)/.lab
LOCK := requirements/lock.txt
LOCK_VENV := .venv-lock
UV_VERSION := 0.13.15
# JupyterLab refuses to run as root unless told; root is common in containers.
LAB_ROOT := $(if $(filter 0,$(shell id -u)),--allow-root)
LAB_ARGS ?=


.PHONY: help install lock test lint format bench report paper lab check-pages clean

help: ## list the targets
	@grep -hE '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | \
		awk 'BEGIN {FS = ":.*?## "}; {printf "  %-10s %s\n", $$1, $$2}'

# uv installs the locked versions in seconds where pip takes a minute; where uv cannot be had
# or cannot install (no PyPI, only a local index that pip is configured for), pip does it.
# --compile-bytecode: uv, unlike pip, writes no .pyc files by default, and where Python may not
# write them either (PYTHONDONTWRITEBYTECODE, a read-only venv) every process would compile
# numpy, pandas, scipy and matplotlib from source again: 19 s instead of 3 s to import them.
$(INSTALLED): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	{ $(BIN)/python -m pip install --quiet uv==$(UV_VERSION) && \
	  $(BIN)/uv pip install --python $(BIN)/python --quiet --compile-bytecode -c $(LOCK) \
	    -e '.[dev,dask,gym]'; } || \
	  $(BIN)/python -m pip install --quiet -c $(LOCK) -e '.[dev,dask,gym]'
	$(BIN)/python -m ipykernel install --sys-prefix --name rsrl --display-name "rsrl (.venv)"
	touch $@

install: $(INSTALLED) ## create .venv/ and install rsrl (editable) at the locked versions, and its kernel
	@echo "rsrl installed in $(VENV)/"

lock: ## refresh requirements/lock.txt: the newest versions pyproject allows, from a fresh venv
	rm -rf $(LOCK_VENV)
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(LOCK_VENV)/bin/python -m pip install --quiet -e '.[dev,dask,gym]'
	mkdir -p $(dir $(LOCK))
	{ echo "# Known-good versions for make install (pip install -c). Refresh: make lock."; \
	  $(LOCK_VENV)/bin/python -m pip freeze --exclude-editable; } > $(LOCK).tmp
	mv $(LOCK).tmp $(LOCK)
	rm -rf $(LOCK_VENV)
	@echo "wrote $(LOCK); make install picks it up"

lint: $(INSTALLED) ## ruff lint and format check
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(INSTALLED) ## ruff format and safe fixes
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# Two workers (one per core of the machines CI runs on); a module's tests stay on one worker, so
# its fixtures are computed once. The quick suite leaves out the tests marked slow (whole
# pipelines in subprocesses, kills, rendered pages, the wheel); SUITE=full runs every case, as CI does.
SUITE ?= quick
test: lint ## lint, then the quick tests on every core (SUITE=full: every case, as CI runs them)
	$(BIN)/pytest -q -n auto --dist loadscope $(if $(filter full,$(SUITE)),,-m "not slow")

bench: $(INSTALLED) ## benchmarks: engine, runner and report speed and memory; ends with the targets table
	$(BIN)/python benchmarks/bench_engine.py
	$(BIN)/python benchmarks/bench_runner.py
	$(BIN)/python benchmarks/bench_report.py
	$(BIN)/python benchmarks/bench_mapgen.py
	$(BIN)/python benchmarks/bench_study.py
	$(BIN)/python benchmarks/bench_limits.py
	$(BIN)/python benchmarks/bench_start.py
	$(BIN)/python benchmarks/bench_targets.py --all --pages

# rsrl decides what is fresh, not Make: `rsrl run all` computes only what its cache lacks and
# leaves fresh tables alone; `rsrl report` renders only the pages whose inputs (notebook,
# package code, data, parameters) changed. The experiments are the study's (rsrl/paper/*.toml):
# none is named here.
report: $(INSTALLED) ## run what is not cached, execute the notebooks, write reports/*.html
	$(BIN)/rsrl run all
	$(BIN)/rsrl report
	@echo "open reports/index.html"

paper: $(INSTALLED) ## write reports/paper/: the paper's figures, tables, claims, provenance
	$(BIN)/rsrl run all
	$(BIN)/rsrl export --bundle reports/paper $(if $(FIGURE_WIDTH),--figure-width $(FIGURE_WIDTH))
	@echo "reports/paper/ is ready to copy into a paper (see its PROVENANCE.md)"

$(LAB): $(INSTALLED)
	$(BIN)/python -m pip install --quiet -c $(LOCK) -e '.[dev,dask,gym,notebooks]'
	touch $@

lab: $(LAB) ## start JupyterLab on notebooks/, the explorer open, the project's kernel (LAB_ARGS=...)
	@echo "JupyterLab on notebooks/: open the http://127.0.0.1:8888/lab?token=... address it prints"
	cd notebooks && ../$(BIN)/jupyter lab explore.ipynb $(LAB_ROOT) $(LAB_ARGS)

# Debian's chromium package (apt-get install chromium); without it this says so and passes.
check-pages: $(INSTALLED) ## open reports/*.html in headless Chromium: overflow, images, console errors; screenshots
	$(BIN)/python -m rsrl.publish.browser reports

clean: ## remove the environment, caches and build files (keeps data/ and reports/)
	rm -rf $(VENV) $(LOCK_VENV) build *.egg-info .pytest_cache .ruff_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
