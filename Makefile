# Two commands on a fresh machine: `make demo` (whole pipeline on simulated sessions) and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
A2F := $(VENV)/bin/a2f
STAMP := $(VENV)/.installed-stamp
JOBS ?= 2

.PHONY: demo test bench setup clean-workspace

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(A2F) -C . run -j $(JOBS)
	$(A2F) -C . status

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) bench/runner_noop.py
	$(PY) bench/simulate.py

clean-workspace:
	rm -rf .a2f logs raw imported aligned shards models reports pipelines.lock
