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

REAL := ../shared/data/livelink-neurosync

demo: $(STAMP)
	@# the real Live Link capture, when present, as subset LL: never trained on, scored in the report
	@if [ -f $(REAL)/testset.csv ] && [ ! -d raw/LL/neurosync ]; then \
	  $(A2F) -C . add-take --solver $(REAL)/testset.csv --audio $(REAL)/audio.wav --subset LL --take neurosync; fi
	$(A2F) -C . run -j $(JOBS)
	$(A2F) -C . status
	$(PY) bench/check_demo.py reports/rmse.json

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(PY) bench/runner_noop.py
	$(PY) bench/simulate.py
	$(PY) bench/features.py
	$(PY) bench/loader.py
	$(PY) bench/pipeline.py
	$(PY) bench/inference.py

clean-workspace:
	rm -rf .a2f logs fixtures raw imported aligned features shards models reports pipelines.lock
