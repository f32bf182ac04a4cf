# Quick start: `make run` (set up and start the studio), `make test` (set up and run the tests).
# Both create .venv on first use and reinstall when pyproject.toml changes.

PYTHON ?= python3.11
VENV   ?= .venv
BIN     = $(VENV)/bin

.PHONY: run test bench clean

$(VENV)/.installed: pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $@

run: $(VENV)/.installed
	$(BIN)/aia

# One worker per core, each test file on one worker (its module fixtures are set up once).
test: $(VENV)/.installed
	$(BIN)/python -m pytest -q -n auto --dist loadfile

bench: $(VENV)/.installed
	$(BIN)/aia bench step --json docs/results/step_cost.json
	$(BIN)/aia bench oracle --json docs/results/oracle.json

clean:
	rm -rf $(VENV) .pytest_cache
