# Two commands do the whole set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: demo test test-sitl bench clean chromium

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

# The live map's browser test drives Debian's chromium: installed here when it is missing and apt-get can
# (as root); elsewhere that one test is skipped, with a line saying so.
chromium:
	@command -v chromium >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; } || \
	  echo "chromium is missing and cannot be installed here: the live map's browser test will be skipped"

test: $(VENV)/.installed-test chromium
	$(BIN)/ruff check --no-cache planner missions gateway sitl_stubs zsp bench scripts tests
	$(BIN)/lint-imports --no-cache
	@# The real-firmware tier flies at the wall clock's pace, mostly waiting on the copter: it runs beside
	@# the rest, its output printed once both have ended; either failing fails the target. The rest runs on
	@# two workers (pytest-xdist, a file per worker at a time): many of its tests also fly simulated fleets at
	@# the wall clock's pace.
	@$(BIN)/python -m pytest -m sitl -p no:cacheprovider >$(VENV)/sitl-tier.log 2>&1 & tier=$$!; \
	  trap 'kill $$tier 2>/dev/null' INT TERM; \
	  $(BIN)/python -m pytest -m 'not sitl' -n 2 --dist loadfile; rest=$$?; \
	  wait $$tier; code=$$?; \
	  echo "--- the real-firmware tier (pytest -m sitl), run beside the rest ---"; cat $(VENV)/sitl-tier.log; \
	  [ $$rest -eq 0 ] && [ $$code -eq 0 ]

test-sitl: $(VENV)/.installed-test
	$(BIN)/python -m pytest -m sitl

bench: $(VENV)/.installed-test
	$(BIN)/python bench/planner.py
	$(BIN)/python bench/upload.py

clean:
	rm -rf $(VENV) zsp-out .pytest_cache .hypothesis
