# softact: two commands do all the set-up.
#   make run   create .venv from environment.lock if missing or stale, execute every notebook whose inputs changed,
#              regenerate figures/ and REPRODUCTION.md (SOFTACT_FIGURES=figures/, SOFTACT_REPORT=.: notebooks run
#              any other way write their figures to build/figures/, the report to build/);
#              `make figures/NAME.png` runs only the notebooks that figure needs
#   make test  same environment, then the unit tests and nbval over every notebook, side by side
SHELL := /bin/bash
# Python writes its bytecode caches (an environment that forbids them makes every process, each
# test worker, rig simulator and notebook kernel, compile numpy, pandas, ... and softact afresh)
unexport PYTHONDONTWRITEBYTECODE
# a notebook that fails leaves papermill's partial output notebook behind: delete it, so the next
# make run does not take that notebook for done
.DELETE_ON_ERROR:
PYTHON ?= python3.11
# every core: make run executes independent notebooks side by side, make test runs the unit tests
# and the notebooks (one notebook per worker: its cells share a kernel) on JOBS workers
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
NOTEBOOKS := $(sort $(wildcard notebooks/[0-9][0-9]_*.ipynb))
# papermill -f options: params/ci/<notebook stem>.yaml when present
ci_params = $$(f=params/ci/$$(basename $(1) .ipynb).yaml; test -f $$f && echo -f $$f)
# numeric libraries on their baseline x86-64 code paths (OpenBLAS's Nehalem kernels: x86-64-v2, numpy's own baseline;
# numpy without its AVX2/AVX-512 loops; OpenCV unoptimised: see softact.vision), so that figures and checked
# numbers are the same bytes on any x86-64 machine, whatever SIMD extensions it has
CPU_BASELINE := OPENBLAS_CORETYPE=Nehalem NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR" SOFTACT_CPU_BASELINE=1

# ---------------------------------------------------------------------------- make run: one target
# per notebook, build/run/NN_name.ipynb, with its inputs (the notebook, its parameters, the data it
# reads, the library, the results of the notebooks it reads) and its figures as outputs, so that
# `make figures/NAME.png` runs only what that figure needs and `make run` runs independent
# notebooks side by side (no two write the same file).
RUN_DIR := build/run
KERNELS := build/kernels.stamp
RESULTS := build/results
LIB_SOURCES := $(shell find lib/softact -name '*.py')
PAPER_DATA := $(shell find data/paper -type f)
RUNS_DATA := $(shell find data/runs -type f)
MEMBRANE := lib/softact/data/hbma_published_mpi.json
# results one notebook reads from another, passed as parameters (the library knows no notebook's files)
NB02_MODELS := $(RESULTS)/02_mpi_grid_search/grid/best_model.json $(RESULTS)/02_mpi_grid_search/poly_p_of_h.json
run_inputs_03_controller_runs := -p mpi_model_file $(CURDIR)/$(word 1,$(NB02_MODELS)) -p poly_model_file $(CURDIR)/$(word 2,$(NB02_MODELS))

inputs_00_published_models := $(PAPER_DATA)
inputs_01_characterisation := $(PAPER_DATA) $(RUNS_DATA) $(MEMBRANE)
inputs_02_mpi_grid_search := $(PAPER_DATA) $(RUNS_DATA) $(MEMBRANE)
inputs_03_controller_runs := $(PAPER_DATA) $(RUNS_DATA) $(MEMBRANE) $(NB02_MODELS)
inputs_05_vision :=
inputs_06_yeoh_and_membrane := $(PAPER_DATA) $(wildcard data/treloar/*)
inputs_07_pressure_loop := $(PAPER_DATA)
inputs_08_sbpsa := $(PAPER_DATA)
# the report reads the results the other notebooks saved
inputs_09_figures_and_report := $(PAPER_DATA) $(RUN_DIR)/02_mpi_grid_search.ipynb $(RUN_DIR)/03_controller_runs.ipynb \
  $(RUN_DIR)/07_pressure_loop.ipynb $(RUN_DIR)/08_sbpsa.ipynb

figures_00_published_models := seed000_fig4_published_mpi_time seed000_fig5_published_models seed000_published_mpi_inverse
figures_01_characterisation := seed000_fig4_characterisation seed000_fig5_characterisation_loops
figures_02_mpi_grid_search := identify_preprocessing identify_grid_rmse identify_fig5_fitted_models identify_residuals \
  identify_validation
figures_03_controller_runs := seed000_fig6_full_inflation seed000_fig7_steady_errors_full seed000_fig8_half_inflation \
  seed000_fig9_steady_errors_half
figures_05_vision := vision_calibration vision_segmentation vision_apex_error vision_looks vision_looks_error
figures_06_yeoh_and_membrane := materials_treloar_yeoh seed002_table1_stress materials_membrane_shapes seed000_plateau_membrane
figures_07_pressure_loop := seed002_pump_valve seed002_table7_step seed002_fig26_staircase seed002_fig27_square
figures_08_sbpsa := seed001_fig4_workspace seed001_eq12_hysteresis_fit seed001_fig5_p2p_x seed001_fig6_p2p_y \
  seed001_fig7_p2p_z seed001_fig8_p2p_error seed001_p2p_paths_and_gains seed001_eq13_literal_vs_operating_point \
  seed001_fig9_to_11_sine_tracking seed001_fig12_to_14_triangle_tracking
figures_09_figures_and_report := seed002_fig30_pose_table8 seed002_fig32_repeatability

NB_STEMS := $(patsubst notebooks/%.ipynb,%,$(NOTEBOOKS))
run_stamps = $(addprefix $(RUN_DIR)/,$(addsuffix .ipynb,$(1)))
RUN_STAMPS := $(call run_stamps,$(NB_STEMS))
figure_files = $(foreach f,$(figures_$(1)),figures/$(f).png figures/$(f).pdf)

define notebook_rule
$(RUN_DIR)/$(1).ipynb: notebooks/$(1).ipynb $(wildcard params/default/$(1).yaml) $(inputs_$(1)) $(LIB_SOURCES) | $(STAMP)
	@mkdir -p $(RUN_DIR) figures
	@echo "== notebooks/$(1).ipynb"
	$(CPU_BASELINE) SOFTACT_FIGURES=$(CURDIR)/figures SOFTACT_REPORT=$(CURDIR) $(BIN)/papermill --cwd notebooks -k python3 $(addprefix -f ,$(wildcard params/default/$(1).yaml)) $(run_inputs_$(1)) notebooks/$(1).ipynb $$@
$(call figure_files,$(1)): $(RUN_DIR)/$(1).ipynb ;
endef
$(foreach s,$(NB_STEMS),$(eval $(call notebook_rule,$(s))))
$(NB02_MODELS): $(RUN_DIR)/02_mpi_grid_search.ipynb ;
REPRODUCTION.md: $(RUN_DIR)/09_figures_and_report.ipynb ;

.PHONY: run run-lane kernels notebooks test unit nbval nbval-refs bench lab clean env firmware-check ui-check flaky-hunt \
  book book-check book-check-notebooks package-check binder-check

env: $(STAMP)

# uv (pinned with its hashes in tools/uv.lock) installs exactly the locked environment (sync: what
# the lock lists, nothing resolved; see requirements.in), in seconds rather than pip's minute; no
# bytecode compiled up front (17 s for the 11,000 files of the environment): each module's is
# written when a process first imports it (see PYTHONDONTWRITEBYTECODE above): a third of them
$(STAMP): environment.lock pyproject.toml tools/uv.lock
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --require-hashes -r tools/uv.lock
	$(BIN)/uv pip sync --quiet --python $(BIN)/python --require-hashes environment.lock
	$(BIN)/uv pip install --quiet --python $(BIN)/python --no-deps --no-build-isolation -e .
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (softact)" >/dev/null
	@touch $(STAMP)

# the numba kernels compiled once into their on-disk cache, two lanes side by side
# (tools/compile-kernels), before the test workers and nbval's notebook kernels, which then load
# them (four workers would each compile them again); again when a module that defines kernels
# changes. make run does not wait for them: its notebooks, side by side, compile what each needs
$(KERNELS): $(STAMP) tools/compile-kernels $(shell grep -l '@.*njit' $(LIB_SOURCES))
	@mkdir -p build; \
	$(BIN)/python tools/compile-kernels hysteresis & lane=$$!; \
	$(BIN)/python tools/compile-kernels fits && wait $$lane && touch $@
kernels: $(KERNELS)

run: $(STAMP)
	@start=$$(date +%s); \
	$(MAKE) --no-print-directory -j$(JOBS) notebooks; rc=$$?; \
	echo "make run: $$(( $$(date +%s) - start )) s"; exit $$rc

# make starts a notebook that needs another's results only after it has started every other one:
# so 03 runs in 02's lane (a make of its own: 02, then 03), the others beside it longest first, the
# report, which reads them all, last; a notebook not named here with the others, after them
RUN_LANE := 02_mpi_grid_search 03_controller_runs
RUN_LAST := 09_figures_and_report
RUN_FIRST := 05_vision 08_sbpsa 07_pressure_loop 06_yeoh_and_membrane 00_published_models
notebooks: run-lane $(call run_stamps,$(filter $(NB_STEMS),$(RUN_FIRST)) \
  $(filter-out $(RUN_FIRST) $(RUN_LANE) $(RUN_LAST),$(NB_STEMS)))
	@$(MAKE) --no-print-directory $(call run_stamps,$(RUN_LAST))
run-lane: | $(STAMP)
	@$(MAKE) --no-print-directory $(call run_stamps,$(lastword $(RUN_LANE)))

# the unit tests on every core (pytest-xdist), in a fixed order (tools/flaky-hunt shuffles it); two
# workers per core, as many tests spend their time waiting on a real-time rig on a pseudo-terminal,
# each idle worker's test handed to a busy one's neighbour (worksteal)
UNIT_WORKERS ?= $(shell echo $$(( 2 * $(JOBS) )))
unit: $(KERNELS)
	$(BIN)/python -m pytest -q -p no:randomly -n $(UNIT_WORKERS) --dist worksteal tests lib

# notebooks prepared with the CI parameters, their checked cells' reference outputs put in place;
# run side by side, one notebook per worker, except the report, which reads what the others saved;
# the cells of each notebook in order (pytest-randomly would shuffle a notebook's cells like a module's tests)
REPORT_NB := notebooks/09_figures_and_report.ipynb
NBVAL = $(CPU_BASELINE) SOFTACT_OUTPUT=$(CURDIR)/build/ci $(BIN)/python -m pytest -q -p no:cacheprovider \
  -p no:randomly --nbval-lax --nbval-current-env -o addopts=""
nbval: $(KERNELS)
	@rm -rf build/ci && mkdir -p build/ci && \
	$(BIN)/python tests/nbval/refs.py prepare build/ci $(NOTEBOOKS) && \
	$(NBVAL) -n $(JOBS) --dist loadfile $(filter-out build/ci/$(notdir $(REPORT_NB)),$(addprefix build/ci/,$(notdir $(NOTEBOOKS)))) && \
	$(NBVAL) build/ci/$(notdir $(REPORT_NB))

# record the checked cells' outputs (run after an intended change of a key number)
nbval-refs: $(STAMP)
	@rm -rf build/ci-refs && mkdir -p build/ci-refs; \
	for nb in $(NOTEBOOKS); do \
	  $(CPU_BASELINE) SOFTACT_OUTPUT=$(CURDIR)/build/ci-refs $(BIN)/papermill --cwd notebooks -k python3 $(call ci_params,$$nb) "$$nb" "build/ci-refs/$$(basename $$nb)" || exit 1; \
	done; \
	$(BIN)/python tests/nbval/refs.py update build/ci-refs

# the unit tests and nbval side by side (after the kernels, which both need): nbval's notebook
# kernels fill the time the unit tests' workers wait on real-time rigs, and the unit tests the
# time nbval runs the report alone; each line of their output whole (--output-sync=line)
test: $(STAMP)
	@start=$$(date +%s); \
	$(MAKE) --no-print-directory -j2 --output-sync=line unit nbval; rc=$$?; \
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
# Chromium and chromedriver for the browser checks, from Debian when missing ($(1): the target)
define need_chromium
	@missing=""; \
	test -x /usr/bin/chromium || missing="$$missing chromium"; \
	test -x /usr/bin/chromedriver || missing="$$missing chromium-driver"; \
	tools/need-debian $(1) \
	  "Install Chromium and its matching chromedriver as /usr/bin/chromium and /usr/bin/chromedriver" $$missing
endef

ui-check: $(STAMP)
	$(call need_chromium,ui-check)
	$(BIN)/python tests/ui/check.py

# the unit suite RUNS times in random order with every core also kept busy: reports every test
# that failed at least once, with the seeds of the orders it failed in
RUNS ?= 5
flaky-hunt: $(KERNELS)
	tools/flaky-hunt $(RUNS)

# ---------------------------------------------------------------------------- the book
# make book: README, a page per notebook as make run executed them (build/run/; nothing is executed
# again), REPRODUCTION.md, docs/ and the API reference, as static HTML in build/book/ (book/build.py)
book: $(RUN_STAMPS) REPRODUCTION.md | $(STAMP)
	$(BIN)/python book/build.py

# make book-check: the notebooks run with the CI parameters into build/book-check/run/ (what they
# write under build/book-check/output/, never figures/), the book built from them, every page
# opened in headless Chromium (tests/ui/book_check.py); screenshots in build/book-check/
BOOK_CHECK := build/book-check
define book_check_rule
$(BOOK_CHECK)/run/$(1).ipynb: notebooks/$(1).ipynb $(wildcard params/ci/$(1).yaml) $(filter-out $(RUN_DIR)/% $(NB02_MODELS),$(inputs_$(1))) $(LIB_SOURCES) | $(STAMP)
	@mkdir -p $(BOOK_CHECK)/run
	@echo "== notebooks/$(1).ipynb (CI parameters)"
	SOFTACT_OUTPUT=$(CURDIR)/$(BOOK_CHECK)/output $(BIN)/papermill --cwd notebooks -k python3 $(addprefix -f ,$(wildcard params/ci/$(1).yaml)) notebooks/$(1).ipynb $$@
endef
$(foreach s,$(NB_STEMS),$(eval $(call book_check_rule,$(s))))
# the report reads the results of the notebooks it reports on
$(BOOK_CHECK)/run/09_figures_and_report.ipynb: $(addprefix $(BOOK_CHECK)/run/,02_mpi_grid_search.ipynb \
  03_controller_runs.ipynb 07_pressure_loop.ipynb 08_sbpsa.ipynb)

book-check-notebooks: $(addprefix $(BOOK_CHECK)/run/,$(addsuffix .ipynb,$(NB_STEMS)))

book-check: $(STAMP)
	$(call need_chromium,book-check)
	$(MAKE) --no-print-directory -j$(JOBS) book-check-notebooks
	@start=$$(date +%s); \
	$(BIN)/python book/build.py --run $(BOOK_CHECK)/run --report $(BOOK_CHECK)/output/REPRODUCTION.md \
	  --out $(BOOK_CHECK)/book && \
	$(BIN)/python tests/ui/book_check.py $(BOOK_CHECK)/book --out $(BOOK_CHECK); rc=$$?; \
	echo "make book-check (book and browser): $$(( $$(date +%s) - start )) s"; exit $$rc

# the library as a wheel outside the workbook: built, installed with the locked dependencies into a
# fresh environment in a temporary folder, its commands run there on the bundled log (tools/package-check)
package-check: $(STAMP)
	tools/package-check $(BIN)/python $(PYTHON)

# the Binder configuration (binder/: requirements, runtime, postBuild) run step by step in a fresh
# environment, then notebook 00 on its kernel (tools/binder-check)
binder-check:
	tools/binder-check $(PYTHON)

bench: $(STAMP)
	@for b in bench/[!_]*.py; do echo "== $$b"; $(BIN)/python $$b || exit 1; done

lab: $(STAMP)
	$(BIN)/jupyter lab notebooks

clean:
	rm -rf build .pytest_cache
