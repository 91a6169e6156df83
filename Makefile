# smcdesign — every target creates .venv and installs the package if needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow lint bench docs clean

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/smcdesign reproduce --out reports/paper

test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -n 2 -m "not slow" --doctest-modules smcdesign tests

test-slow: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -m slow tests

lint: $(STAMP)
	$(BIN)/ruff check smcdesign tests benchmarks
	$(BIN)/mypy smcdesign

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_sim.py
	$(BIN)/python benchmarks/bench_closed_loop.py
	$(BIN)/python benchmarks/bench_identification.py
	$(BIN)/python benchmarks/bench_montecarlo.py

docs: $(STAMP)
	$(BIN)/sphinx-build -W --keep-going -b html docs docs/_build/html

clean:
	rm -rf $(VENV) build *.egg-info
