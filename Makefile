# mobman — developer tasks.  `make help` lists the targets.
SHELL := bash
.SHELLFLAGS := -euo pipefail -c
.DEFAULT_GOAL := help
MAKEFLAGS += --no-builtin-rules

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
LOCK   := environment/requirements.lock
# What `make lock` resolves; the lock is the frozen result of installing exactly this.
LOCK_SPEC := setuptools==80.9.0 jupyter-book==1.0.4 numpy scipy matplotlib pandas numba nbval pytest tqdm dask[distributed]

BOOK_OUT   := book/_build/html
FIGURE_DIR := $(abspath $(BOOK_OUT)/figures)
NOTEBOOKS  := $(wildcard notebooks/*.ipynb)
# Notebook kernels: drop any inherited MPLBACKEND (Agg would suppress inline figures and
# break nbval's stored outputs) and make the venv's "python3" kernelspec win over user ones.
KERNEL_ENV := env -u MPLBACKEND JUPYTER_PATH=$(abspath $(VENV)/share/jupyter)
# The book's source root is the repository root, so notebooks/ is used in place.
JB_BUILD := $(BIN)/jupyter-book build . --config book/_config.yml --toc book/_toc.yml \
            --path-output book --all -W -n
NBVAL := $(BIN)/python -m pytest --nbval --nbval-current-env \
         --nbval-sanitize-with environment/nbval-sanitize.cfg --nbval-cell-timeout=600

.PHONY: help venv .venv test book notebooks reproduce bench lock clean distclean

help: ## list the targets
	@echo "make targets:"
	@grep -E '^[a-z.][a-zA-Z_. -]*:.*## ' $(MAKEFILE_LIST) | sed -E 's/^([^:]*):.*## /  \1\t/' | expand -t 14

# --- environment -----------------------------------------------------------
$(STAMP): $(LOCK) pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -r $(LOCK)
	$(BIN)/python -m pip install --no-deps --no-build-isolation -e .
	touch $@

venv .venv: $(STAMP) ## create/refresh .venv from the lock (plus mobman, editable)

lock: ## re-resolve and rewrite environment/requirements.lock from a temporary venv
	environment/make_lock.sh $(PYTHON) $(LOCK) $(LOCK_SPEC)

# --- checks ----------------------------------------------------------------
test: $(STAMP) ## unit tests, then notebooks against their stored outputs (nbval)
	MPLBACKEND=Agg $(BIN)/python -m pytest tests
ifneq ($(NOTEBOOKS),)
	$(KERNEL_ENV) MOBMAN_FIGURE_DIR=$(abspath figures) $(NBVAL) $(NOTEBOOKS)
else
	@echo "no notebooks in notebooks/: nbval step skipped"
endif

book/cite.md: CITATION.cff book/make_cite_page.py | $(STAMP)
	$(BIN)/python book/make_cite_page.py CITATION.cff $@

book: $(STAMP) book/cite.md ## execute the notebooks and build the HTML book in book/_build/html
	mkdir -p $(FIGURE_DIR)
	$(KERNEL_ENV) MOBMAN_FIGURE_DIR=$(FIGURE_DIR) $(JB_BUILD)
	@echo "book: $(BOOK_OUT)/index.html"

notebooks: $(STAMP) ## re-execute notebooks in place (NB=notebooks/07_simulations.ipynb for one)
	$(KERNEL_ENV) $(BIN)/python notebooks/execute.py $(or $(NB),$(NOTEBOOKS))

# --- runs ------------------------------------------------------------------
reproduce: $(STAMP) ## regenerate the paper's figures into figures/
	MPLBACKEND=Agg $(BIN)/python -m mobman reproduce --out figures

bench: $(STAMP) ## run the benchmarks
	$(BIN)/python -m mobman bench

# --- cleaning --------------------------------------------------------------
clean: ## remove build outputs and caches (keeps .venv)
	rm -rf book/_build book/cite.md figures .pytest_cache .mobman-cache *.egg-info
	find . -path ./$(VENV) -prune -o \( -name __pycache__ -o -name .ipynb_checkpoints \) -type d -print0 | xargs -0 -r rm -rf
	find . -path ./$(VENV) -prune -o \( -name '*.nbi' -o -name '*.nbc' \) -type f -print0 | xargs -0 -r rm -f

distclean: clean ## clean, and remove .venv
	rm -rf $(VENV)
