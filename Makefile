# Set-up on a fresh machine: `make repro` runs the pipeline, `make test` the test suite.
# Both create .venv and install the project with the pins in constraints.txt (torch 2.13.0, CPU build).
PYTHON ?= python3
VENV ?= .venv
BIN := $(abspath $(VENV))/bin
STAMP := $(VENV)/.installed
RUN := PATH="$(BIN):$$PATH"

.PHONY: setup repro verify lint test test-fast test-repeat test-browser bench experiments ray-experiments experiments-sequential figures baselines results pacman clean

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --disable-pip-version-check -c constraints.txt -e '.[test]'
	touch $@

repro: $(STAMP)
	$(RUN) dvc repro
	$(RUN) python scripts/summary.py

# docs/results.md, the results page, from docs/claims.yaml and the committed result files (scripts/results_page.py).
results: $(STAMP)
	$(RUN) python scripts/results_page.py

# The metrics of this run against the committed ones, within a tolerance (scripts/verify.py).
verify: $(STAMP)
	$(RUN) python scripts/verify.py

# Lint and format check (ruff, configured in pyproject.toml); `ruff format .` fixes the format.
lint: $(STAMP)
	$(RUN) ruff check .
	$(RUN) ruff format --check .

# Every test tier but the browser one (CI runs this, then test-browser) after the lint; test-fast also leaves out the
# end-to-end tests marked slow.
# -n auto --dist loadfile: one worker per core (pytest-xdist), each test file in one worker (its session fixtures
# are built once).
PYTEST := python -m pytest -n auto --dist loadfile

test: lint
	$(RUN) $(PYTEST) -m "not browser"

test-fast: $(STAMP)
	$(RUN) $(PYTEST) -m "not slow and not browser"

# The browser tier (marker `browser`, left out of test and test-fast): the pages of `dvc plots show` in headless
# Chromium from Debian's `chromium` package (apt-get install chromium), driven by playwright; it skips without them.
# Screenshots: reports/browser/<project>.png.
test-browser: $(STAMP)
	$(RUN) python -m pytest -m browser -rs

# The slow tier REPEAT times in a row (default 3), stopping at the first failing run: a check for flaky tests.
REPEAT ?= 3
test-repeat: $(STAMP)
	for i in $$(seq $(REPEAT)); do echo "slow tier, run $$i of $(REPEAT)"; $(RUN) $(PYTEST) -m slow || exit 1; done

bench: $(STAMP)
	$(RUN) python benchmarks/horde.py

# The paper's figures: `make experiments`, or one of them: `make fig5_rank`. experiments/ is a DVC project of its
# own; every stage builds its own world and ground truth, so it reads no root pipeline artefact. `make experiments`
# runs the stale cells on Ray (docs/cluster.md), one per core, or over the cluster at RAY_ADDRESS, recorded in
# experiments/dvc.lock as a sequential `dvc repro` records them (`make experiments-sequential`: that repro itself).
# One figure's cells and report: make experiments EXPERIMENT=fig5_rank. `make ray-experiments` is the same target.
experiments ray-experiments: $(STAMP)
	$(RUN) uvfa ray-repro -C experiments $(EXPERIMENT)

experiments-sequential: $(STAMP)
	cd experiments && $(RUN) dvc repro $(EXPERIMENT)

# The paper's figures alone (every stage of experiments/ but the baselines), on Ray like `make experiments`.
figures: $(STAMP)
	$(RUN) uvfa ray-repro -C experiments --exclude baselines --exclude baselines_cell

# The field's baselines beside the UVFA (HER, goal-conditioned DQN; experiments/README.md), on Ray like the figures.
baselines: $(STAMP)
	$(RUN) uvfa ray-repro -C experiments baselines

# fig3 and fig7 have a four-rooms half and a LavaWorld half (lava_fig3_learning_curves, lava_fig7_interpolation).
fig3_learning_curves fig7_interpolation: $(STAMP)
	cd experiments && $(RUN) dvc repro $@ lava_$@

fig%: $(STAMP)
	cd experiments && $(RUN) dvc repro fig$*

# Ms Pacman (section 5.2, Fig. 10): pacman/ is a DVC project of its own (see pacman/README.md).
pacman: $(STAMP)
	cd pacman && $(RUN) dvc repro

clean:
	rm -rf $(VENV) .pytest_cache
