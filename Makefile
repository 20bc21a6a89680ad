# softact: two commands do all the set-up.
#   make run   create .venv from environment.lock if missing or stale, execute every notebook, regenerate figures/
#              (SOFTACT_FIGURES=figures/: notebooks run any other way write their figures to build/figures/)
#   make test  same environment, then the unit tests and nbval over every notebook
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]_*.ipynb))
# papermill -f options: params/{default,ci}/<notebook stem>.yaml when present
default_params = $$(f=params/default/$$(basename $(1) .ipynb).yaml; test -f $$f && echo -f $$f)
ci_params = $$(f=params/ci/$$(basename $(1) .ipynb).yaml; test -f $$f && echo -f $$f)
# numeric libraries on their baseline x86-64 code paths (OpenBLAS's Nehalem kernels: x86-64-v2, numpy's own baseline;
# numpy without its AVX2/AVX-512 loops; OpenCV unoptimised: see softact.vision), so that figures and checked
# numbers are the same bytes on any x86-64 machine, whatever SIMD extensions it has
CPU_BASELINE := OPENBLAS_CORETYPE=Nehalem NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR" SOFTACT_CPU_BASELINE=1

.PHONY: run test unit nbval nbval-refs bench lab clean env firmware-check ui-check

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
	  $(CPU_BASELINE) SOFTACT_FIGURES=$(CURDIR)/figures $(BIN)/papermill --cwd notebooks -k python3 $(call default_params,$$nb) "$$nb" "build/run/$$(basename $$nb)" || exit 1; \
	done; \
	echo "make run: $$(( $$(date +%s) - start )) s"

unit: $(STAMP)
	$(BIN)/python -m pytest -q tests lib

# notebooks prepared with the CI parameters, their checked cells' reference outputs put in place
nbval: $(STAMP)
	@rm -rf build/ci && mkdir -p build/ci; \
	for nb in $(NOTEBOOKS); do \
	  $(BIN)/papermill --prepare-only -k python3 $(call ci_params,$$nb) "$$nb" "build/ci/$$(basename $$nb)" >/dev/null 2>&1 || exit 1; \
	done; \
	$(BIN)/python tests/nbval/refs.py inject build/ci && \
	$(CPU_BASELINE) SOFTACT_OUTPUT=$(CURDIR)/build/ci $(BIN)/python -m pytest -q -p no:cacheprovider --nbval-lax --nbval-current-env -o addopts="" build/ci

# record the checked cells' outputs (run after an intended change of a key number)
nbval-refs: $(STAMP)
	@rm -rf build/ci-refs && mkdir -p build/ci-refs; \
	for nb in $(NOTEBOOKS); do \
	  $(CPU_BASELINE) SOFTACT_OUTPUT=$(CURDIR)/build/ci-refs $(BIN)/papermill --cwd notebooks -k python3 $(call ci_params,$$nb) "$$nb" "build/ci-refs/$$(basename $$nb)" || exit 1; \
	done; \
	$(BIN)/python tests/nbval/refs.py update build/ci-refs

test: $(STAMP)
	@start=$$(date +%s); \
	$(MAKE) --no-print-directory unit && $(MAKE) --no-print-directory nbval; rc=$$?; \
	echo "make test: $$(( $$(date +%s) - start )) s"; exit $$rc

# the firmware C (protocol headers, exported model + exact inverse) cross-compiled for the
# Portenta's Cortex-M7 and run under QEMU; installs Debian's cross toolchain and QEMU if missing
firmware-check: $(STAMP)
	@missing=""; \
	command -v arm-none-eabi-gcc >/dev/null || missing="$$missing gcc-arm-none-eabi"; \
	command -v arm-none-eabi-gcc >/dev/null && test -f "$$(arm-none-eabi-gcc -print-file-name=rdimon.specs)" \
	  || missing="$$missing libnewlib-arm-none-eabi"; \
	command -v qemu-system-arm >/dev/null || missing="$$missing qemu-system-arm"; \
	tools/need-debian firmware-check \
	  "Install an arm-none-eabi GCC with newlib (rdimon semihosting specs) and qemu-system-arm" $$missing
	$(BIN)/python firmware/target/check.py

# the notebooks' explorers in JupyterLab, driven by headless Chromium through Selenium
# (tests/ui/check.py); installs Debian's chromium and chromium-driver if missing; screenshots in build/ui/
ui-check: $(STAMP)
	@missing=""; \
	test -x /usr/bin/chromium || missing="$$missing chromium"; \
	test -x /usr/bin/chromedriver || missing="$$missing chromium-driver"; \
	tools/need-debian ui-check \
	  "Install Chromium and its matching chromedriver as /usr/bin/chromium and /usr/bin/chromedriver" $$missing
	$(BIN)/python tests/ui/check.py

bench: $(STAMP)
	@for b in bench/[!_]*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

lab: $(STAMP)
	$(BIN)/jupyter lab notebooks

clean:
	rm -rf build .pytest_cache
