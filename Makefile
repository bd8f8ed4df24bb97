# The README's commands: `make quickstart` (set up, then convert -> train -> evaluate), `make test`
# (set up, then lint once and the suites of the three LeRobot venvs side by side: what CI runs) and
# `make test-fast` (lint, then the suite without the slow end-to-end tests, on .venv/ only). `make setup`
# alone prepares the venvs.
RAW ?= $(DVRK_RAW_DIR)
OUT ?= outputs/quickstart

.PHONY: setup quickstart test test-fast lint

setup:
	bash scripts/setup.sh

quickstart: setup
	bash scripts/quickstart.sh "$(OUT)"

test: setup
	bash scripts/test.sh

test-fast: setup
	bash scripts/test.sh --fast

lint:
	.venv/bin/ruff check . && .venv/bin/ruff format --check .
