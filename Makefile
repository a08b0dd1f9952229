.PHONY: setup fit test test-full lint

setup:
	bash scripts/setup.sh

fit: setup
	.venv/bin/python -m riemann.fit

test: setup
	.venv/bin/python -m pytest

test-full: setup
	.venv/bin/python -m pytest -m "slow or not slow"

lint: setup
	.venv/bin/ruff check riemann tests sweeps
	.venv/bin/ruff format --check riemann tests sweeps
