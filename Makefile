# Two commands: `make run` (the server with the simulated AC-ROV) and `make test` (every test).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test typecheck bench install install-test browser clean api-types node_modules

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

# The console's type check (package.json, pinned in package-lock.json): typescript and
# openapi-typescript in ./node_modules, never a global install.
node_modules/.installed: package.json package-lock.json
	npm ci --no-audit --no-fund --loglevel=error
	touch $@

node_modules: node_modules/.installed

# The console's declarations (acrov_server/frontend/types/api.d.ts) from the server's current /openapi.json
# (tests/server/test_api_types.py fails until they are regenerated and committed).
api-types: install node_modules/.installed
	$(BIN)/python scripts/api_types.py

# Types first (mypy, configured in pyproject.toml: the three packages; tsc over the console's
# modules, acrov_server/frontend/jsconfig.json), then every test.
typecheck: install-test node_modules/.installed
	$(BIN)/mypy
	node_modules/.bin/tsc --noEmit -p acrov_server/frontend/jsconfig.json

test: typecheck browser
	$(BIN)/python -m pytest

bench: install
	$(BIN)/acrov bench

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache node_modules
