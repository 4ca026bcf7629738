# Two commands: `make run` (the server with the simulated AC-ROV) and `make test` (every test).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test typecheck bench install install-test browser clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[compiled]'
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[compiled,test]'
	# MAVProxy, the ground station tests/server/test_mavproxy.py scripts: without its declared
	# dependencies (OpenCV and VTK, 850 MB, for its map and camera modules); headless it needs
	# only pymavlink, pyserial and numpy, which are ours already.
	$(BIN)/python -m pip install --quiet --no-deps 'MAVProxy==1.8.75'
	touch $@ $(VENV)/.installed

install: $(VENV)/.installed
install-test: $(VENV)/.installed-test

run: install
	$(BIN)/acrov serve --data-dir runs  # the repository's runs/, as before the data folder

# Debian's Chromium for the browser tests (a test tool's own browser download fails here).
browser:
	@bash scripts/ensure-chromium.sh

# Types first (mypy, configured in pyproject.toml: the three packages), then every test.
typecheck: install-test
	$(BIN)/mypy

test: typecheck browser
	$(BIN)/python -m pytest

bench: install
	$(BIN)/acrov bench

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache
