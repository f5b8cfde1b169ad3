# The two commands of the README: `make demo` and `make test`.
# Both create a local virtual environment (.venv) on first use and install the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,cluster]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/robomove demo

lint: $(STAMP)
	$(BIN)/ruff check robomove tests bench
	$(BIN)/mypy

test: $(STAMP) lint
	$(BIN)/python -m pytest

# every benchmark script in turn (the MovingAI one takes a few minutes: 9 instances, 20 s cap)
bench: $(STAMP)
	$(BIN)/python bench/parse_bench.py
	$(BIN)/python bench/verify_bench.py
	$(BIN)/python bench/render_bench.py
	$(BIN)/python bench/mapf_bench.py

clean:
	rm -rf $(VENV) build dist .pytest_cache .mypy_cache .ruff_cache .hypothesis
