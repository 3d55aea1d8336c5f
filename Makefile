# Set-up and main jobs. Every target bootstraps .venv (Python 3.12) on a fresh machine first.
PYTHON ?= $(shell command -v python3.12 >/dev/null 2>&1 && python3.12 -c 'import sys' >/dev/null 2>&1 && echo python3.12 \
	|| ls /root/.pyenv/versions/3.12*/bin/python3.12 /usr/local/bin/python3.12 /usr/bin/python3.12 2>/dev/null | head -n 1)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Exact versions of every dependency (CI, benchmarks and committed results); `make lock` refreshes it.
LOCK := requirements/lock.txt
export HF_HUB_OFFLINE ?= 1

.PHONY: install lock demo test lint bench learning clean

$(BIN)/python:
	@test -n "$(PYTHON)" || { echo "Python 3.12 not found: install it or pass PYTHON=/path/to/python3.12"; exit 1; }
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml $(LOCK) | $(BIN)/python
	$(BIN)/pip install -c $(LOCK) -e ".[test,robomimic]"
	touch $(STAMP)

install: $(STAMP)

# Resolve pyproject.toml's ranges afresh in a scratch venv and write the exact versions to the lock.
lock: | $(BIN)/python
	rm -rf .venv-lock && $(PYTHON) -m venv .venv-lock
	.venv-lock/bin/pip install ".[test,robomimic]"
	.venv-lock/bin/pip freeze --exclude-editable | grep -v '^lerobot_policy_histcql' > $(LOCK)
	rm -rf .venv-lock

demo: $(STAMP)
	$(BIN)/python examples/demo.py

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check . && $(BIN)/ruff format --check .

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_convert.py
	$(BIN)/python benchmarks/bench_windows.py
	$(BIN)/python benchmarks/bench_cql.py
	$(BIN)/python benchmarks/bench_bc_wall.py
	$(BIN)/python benchmarks/bench_env_speed.py

# The learning-sanity runs (about 30-45 minutes on 2 cores); results in learning_output/.
learning: $(STAMP)
	HF_HUB_OFFLINE=1 $(BIN)/python benchmarks/bench_learning.py --out learning_output

clean:
	rm -rf $(VENV) .venv-lock build dist *.egg-info demo_output learning_output
