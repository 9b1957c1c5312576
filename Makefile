# drillstring: set-up, main job, tests.  Every target installs what it needs.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.drillstring-installed
OUT    ?= out

.PHONY: setup run test bench clean

setup: $(STAMP)

# Re-runs only when a dependency or packaging file changed (idempotent, fast).
$(STAMP): requirements.txt setup.py setup.cfg package.xml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@touch $@

run: setup
	$(BIN)/drillstring reproduce --out $(OUT)

test: setup
	$(BIN)/python -m pytest -q test

bench: setup
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) build install log $(OUT) .pytest_cache
