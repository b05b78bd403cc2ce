# rwsteer developer entry points. Both main targets create (or reuse) .venv in the
# checkout, so .venv/bin/rwsteer exists after either.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.rwsteer-installed

.PHONY: study reproduce bench test lint imports typecheck pytest docs docs-figures clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

## The main job: the design study on the built-in reference machine
## (writes results/forage-harvester-<UTC timestamp>/report.html and friends).
study: $(STAMP)
	$(BIN)/rwsteer study

## Regenerate the paper's figures (Fig. 2, 4, 5) and the linear-validity study.
reproduce: $(STAMP)
	$(BIN)/rwsteer reproduce fig2 --out results/fig2 --force
	$(BIN)/rwsteer reproduce fig4 --out results/fig4 --force
	$(BIN)/rwsteer reproduce fig5 --out results/fig5 --force
	$(BIN)/rwsteer reproduce validity --out results/validity --force

## Time the batched study against the naive python-control loop.
## benchmarks/study.py: the whole `rwsteer study` process against importing its libraries.
bench: $(STAMP)
	$(BIN)/python benchmarks/sweep.py
	$(BIN)/python benchmarks/c_voltage.py
	$(BIN)/python benchmarks/study.py

## Everything CI checks: lint, format, import contracts, types, tests (with the docstring
## examples), docs.
test: $(STAMP) lint imports typecheck pytest docs

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

## The architecture: layers cli -> studies -> design -> models, no import cycle.
imports: $(STAMP)
	$(BIN)/python tools/check_imports.py

typecheck: $(STAMP)
	$(BIN)/python tools/typecheck.py

pytest: $(STAMP)
	$(BIN)/pytest

## The documentation site, strictly (any warning fails), into build/site; then check
## that the API reference has every public name.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet
	$(BIN)/python tools/check_api_docs.py

## Regenerate docs/figures/*.png (Fig. 2, 4, 5) from `rwsteer reproduce`; commit them.
docs-figures: $(STAMP)
	$(BIN)/python tools/docs_figures.py

clean:
	rm -rf $(VENV) build dist *.egg-info .mypy_cache .ruff_cache .pytest_cache .hypothesis
