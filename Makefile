# Two commands do the whole set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: demo test test-sitl bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed

demo: $(VENV)/.installed
	$(BIN)/zsp demo

test: $(VENV)/.installed-test
	$(BIN)/ruff check --no-cache planner missions gateway sitl_stubs zsp bench scripts tests
	$(BIN)/lint-imports --no-cache
	$(BIN)/python -m pytest

test-sitl: $(VENV)/.installed-test
	$(BIN)/python -m pytest -m sitl

bench: $(VENV)/.installed-test
	$(BIN)/python bench/planner.py
	$(BIN)/python bench/upload.py

clean:
	rm -rf $(VENV) zsp-out .pytest_cache .hypothesis
