# Set-up on a fresh machine: `make repro` runs the pipeline, `make test` the test suite.
# Both create .venv and install the project with the pins in constraints.txt (torch 2.13.0, CPU build).
PYTHON ?= python3
VENV ?= .venv
BIN := $(abspath $(VENV))/bin
STAMP := $(VENV)/.installed
RUN := PATH="$(BIN):$$PATH"

.PHONY: setup repro test bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -c constraints.txt -e '.[test]'
	touch $@

repro: $(STAMP)
	$(RUN) dvc repro

test: $(STAMP)
	$(RUN) python -m pytest

bench: $(STAMP)
	$(RUN) python benchmarks/horde.py

clean:
	rm -rf $(VENV) .pytest_cache
