# Two set-up commands: `make demo` and `make test`. Both create .venv on a fresh machine.
PYTHON ?= python3
# `make install VENV=/tmp/v/venv NPM=none` builds another environment, without the glTF validator
# (tests/cli/test_cli_fresh_venv.py)
VENV ?= .venv
NPM ?= npm
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test lint bench clean

$(STAMP): pyproject.toml package-lock.json
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	if command -v $(NPM) >/dev/null; then $(NPM) ci --no-audit --no-fund --silent; fi  # glTF validator for tests
	touch $(STAMP)

install: $(STAMP)

demo: install
	$(BIN)/efabric demo -o out

lint: install
	$(BIN)/ruff check src tests bench examples

test: lint
	$(BIN)/python -m pytest -q -n auto --maxprocesses=4  # one worker per core, at most 4

bench: install
	@for f in bench/bench_*.py; do echo "== $$f"; $(BIN)/python $$f || exit 1; done

clean:
	rm -rf $(VENV) out build *.egg-info src/*.egg-info
