# Every target bootstraps .venv from pyproject.toml if it is missing or older.
# The interpreter of the new .venv: the first of python3.13, python3.12, python3.11, python3
# on PATH that is Python >= 3.11 (or PYTHON=..., e.g. `make test PYTHON=python3.12`).
ifndef PYTHON
PYTHON := $(shell for p in python3.13 python3.12 python3.11 python3; do \
	$$p -c 'import sys; sys.exit(sys.version_info < (3, 11))' >/dev/null 2>&1 \
	&& { echo $$p; break; }; done)
endif
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench validate clean

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || test -n "$(PYTHON)" || { echo "make: no Python >= 3.11 found \
	(tried python3.13, python3.12, python3.11, python3); install one or set PYTHON=" >&2; exit 1; }
	@echo "make: setting up $(VENV) (a virtual environment with numpy, scipy, numba, h5py," \
	      "MDAnalysis, matplotlib, tqdm, dask.distributed, pytest; once, about 1-2 min) ..."
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)
	@echo "make: $(VENV) is ready; the first run also compiles the simulation kernels once" \
	      "(about 15 s for DSMC, 2-3 min for EDMD)"

demo: $(STAMP)
	$(BIN)/hcs-tracer demo

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

validate: $(STAMP)
	$(BIN)/python -m pytest -q -m slow
	$(BIN)/python validation/table1.py --quick
	$(BIN)/python validation/table1_disks.py --quick
	$(BIN)/python validation/table1_edmd.py --quick --quiet
	$(BIN)/python validation/paper_figures.py --quick --quiet
	$(BIN)/python validation/msd_all_time.py --quick
	$(BIN)/python validation/failure_map.py --quick

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache
