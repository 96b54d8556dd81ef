# Every target bootstraps .venv from pyproject.toml if it is missing or older.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench validate clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/hcs-tracer demo

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

validate: $(STAMP)
	$(BIN)/python -m pytest -q -m slow
	$(BIN)/python validation/table1.py --quick
	$(BIN)/python validation/paper_figures.py --quick --quiet
	$(BIN)/python validation/failure_map.py --quick

clean:
	rm -rf $(VENV) build src/*.egg-info .pytest_cache
