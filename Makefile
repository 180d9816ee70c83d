VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: run test lint bench setup clean

$(STAMP): pyproject.toml
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/netsim run scenarios/quickstart.yaml --out runs/quickstart

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

test: lint
	$(PY) -m pytest -q -n auto --dist loadfile

bench: $(STAMP)
	$(PY) benchmarks/throughput.py
	$(PY) benchmarks/transport_overhead.py
	$(PY) benchmarks/rl_env.py
	$(PY) benchmarks/baselines.py
	$(PY) benchmarks/scale.py --memory
	$(PY) benchmarks/n200.py
	$(PY) benchmarks/verdict_cost.py

clean:
	rm -rf $(VENV) runs
