# The two commands of the README: `make demo` and `make test`.
# Both create a local virtual environment (.venv) on first use and install the project into it,
# every package at the version that constraints.txt pins (`make upgrade-tools` moves the pins).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
LOCK := constraints.txt
STAMP := $(VENV)/.installed
EXTRAS := test,cluster
BACKEND := hatchling editables

.PHONY: demo test test-fast lint format bench upgrade-tools check-python clean

# A virtual environment needs Python >= 3.11 with venv and ensurepip (Debian: python3-venv).
check-python:
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null || { \
	  echo "robomove needs Python 3.11 or newer as '$(PYTHON)' (set PYTHON=... to choose one)." >&2; \
	  exit 1; }
	@$(PYTHON) -c 'import venv, ensurepip' 2>/dev/null || { \
	  echo "'$(PYTHON) -m venv' cannot create virtual environments here: install the venv module" >&2; \
	  echo "(Debian and Ubuntu: apt-get install python3-venv), then run make again." >&2; \
	  exit 1; }

# The build backend (hatchling, and editables for the editable install) comes from the lock too:
# it is installed first and used without build isolation.
$(STAMP): pyproject.toml $(LOCK) | check-python
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c $(LOCK) pip
	$(BIN)/python -m pip install --quiet -c $(LOCK) $(BACKEND)
	$(BIN)/python -m pip install --quiet -c $(LOCK) --no-build-isolation -e '.[$(EXTRAS)]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/robomove demo

lint: $(STAMP)
	$(BIN)/ruff check robomove tests bench
	$(BIN)/ruff format --check robomove tests bench
	$(BIN)/mypy

format: $(STAMP)
	$(BIN)/ruff check --fix robomove tests bench
	$(BIN)/ruff format robomove tests bench

test: $(STAMP) lint
	$(BIN)/python -m pytest

# the developer's loop: no lint, no test marked slow
test-fast: $(STAMP)
	$(BIN)/python -m pytest -m "not slow"

# every benchmark script in turn (the MovingAI one takes a few minutes: 9 instances, 20 s cap)
bench: $(STAMP)
	$(BIN)/python bench/parse_bench.py
	$(BIN)/python bench/verify_bench.py
	$(BIN)/python bench/render_bench.py
	$(BIN)/python bench/mapf_bench.py

# Resolve the newest versions of everything, rewrite the pins, and run the whole suite on them;
# when the suite fails the old pins are put back (and the environment rebuilt on them).
upgrade-tools: check-python
	rm -rf $(VENV).upgrade
	$(PYTHON) -m venv $(VENV).upgrade
	$(VENV).upgrade/bin/python -m pip install --quiet --upgrade pip $(BACKEND)
	$(VENV).upgrade/bin/python -m pip install --quiet --no-build-isolation -e '.[$(EXTRAS)]'
	cp $(LOCK) $(LOCK).old
	{ sed -n '/^#/p' $(LOCK).old; \
	  $(VENV).upgrade/bin/python -m pip freeze --all --exclude-editable | LC_ALL=C sort -f; } > $(LOCK)
	rm -rf $(VENV).upgrade
	if $(MAKE) test; then rm $(LOCK).old; \
	else mv $(LOCK).old $(LOCK); touch $(LOCK); $(MAKE) $(STAMP); exit 1; fi

clean:
	rm -rf $(VENV) $(VENV).upgrade build dist .pytest_cache .mypy_cache .ruff_cache .hypothesis
