# make run / make test work on a fresh clone with only Python 3.11: they create .venv if missing,
# install what each needs (run: the package alone; test: with its dev, plot, distributed, bn,
# peers, pomcp and mitigation extras), then run the main job / the whole test suite.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
RUN_STAMP := $(VENV)/.installed-run
TEST_STAMP := $(VENV)/.installed-test

.PHONY: run test lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

$(RUN_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	touch $(RUN_STAMP)

$(TEST_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[dev,plot,distributed,bn,peers,pomcp,mitigation]'
	touch $(TEST_STAMP) $(RUN_STAMP)

run: $(RUN_STAMP)
	$(BIN)/qbrl compare tiger --agents classical,quantum --runs 5 --steps 20 --seed 0

test: $(TEST_STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist worksteal -rs

lint: $(TEST_STAMP)
	$(BIN)/ruff check qbrl tests scripts

bench: $(RUN_STAMP)
	$(BIN)/python scripts/bench_inference.py

clean:
	rm -rf $(VENV) build *.egg-info
