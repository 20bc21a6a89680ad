# softact: two commands do all the set-up.
#   make run   create .venv from environment.lock if missing or stale, execute every notebook, regenerate figures/
#   make test  same environment, then the unit tests and nbval over every notebook
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]_*.ipynb))

.PHONY: run test unit nbval bench lab clean env

env: $(STAMP)

$(STAMP): environment.lock pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade "pip>=24"
	$(BIN)/python -m pip install --quiet --require-hashes -r environment.lock
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (softact)" >/dev/null
	@touch $(STAMP)

run: $(STAMP)
	@start=$$(date +%s); \
	mkdir -p build/run figures; \
	for nb in $(NOTEBOOKS); do \
	  echo "== $$nb"; \
	  $(BIN)/papermill --cwd notebooks -k python3 $$(test -f params/default/$$(basename $$nb .ipynb).yaml && echo -f params/default/$$(basename $$nb .ipynb).yaml) "$$nb" "build/run/$$(basename $$nb)" || exit 1; \
	done; \
	echo "make run: $$(( $$(date +%s) - start )) s"

unit: $(STAMP)
	$(BIN)/python -m pytest -q tests lib

nbval: $(STAMP)
	@rm -rf build/ci && mkdir -p build/ci; \
	for nb in $(NOTEBOOKS); do \
	  $(BIN)/papermill --prepare-only -k python3 $$(test -f params/ci/$$(basename $$nb .ipynb).yaml && echo -f params/ci/$$(basename $$nb .ipynb).yaml) "$$nb" "build/ci/$$(basename $$nb)" >/dev/null 2>&1 || exit 1; \
	done; \
	$(BIN)/python -m pytest -q -p no:cacheprovider --nbval-lax --nbval-current-env -o addopts="" build/ci

test: $(STAMP)
	@start=$$(date +%s); \
	$(MAKE) --no-print-directory unit && $(MAKE) --no-print-directory nbval; rc=$$?; \
	echo "make test: $$(( $$(date +%s) - start )) s"; exit $$rc

bench: $(STAMP)
	@for b in bench/*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

lab: $(STAMP)
	$(BIN)/jupyter lab notebooks

clean:
	rm -rf build .pytest_cache
