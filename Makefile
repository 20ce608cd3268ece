# Two commands on a fresh machine: `make demo` (whole pipeline on simulated sessions) and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
A2F := $(VENV)/bin/a2f
STAMP := $(VENV)/.installed-stamp
JOBS ?= 2

.PHONY: demo test bench setup clean-workspace

$(STAMP): pyproject.toml
	@# the report's browser test drives Debian's Chromium (no browser download); skipped with its reason where absent
	@command -v chromium >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	  (apt-get install -y -qq chromium >/dev/null 2>&1 || (apt-get update -qq && apt-get install -y -qq chromium >/dev/null)) ; } || \
	  echo "note: chromium not installed (needs root and apt-get): the report's browser test will be skipped"
	python3 -m venv $(VENV)
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e '.[dev,ray]'
	touch $(STAMP)

setup: $(STAMP)

REAL := ../shared/data/livelink-neurosync
FG := ../shared/data/facegood-1114
FG_MOUTH := mouth_suck_dl,mouth_lowerLipDepress_l,mouth_lowerLipDepress_r

demo: $(STAMP)
	@# the real Live Link capture, when present, as subset LL (rig arkit52): pinned to test, never trained on
	@if [ -f $(REAL)/testset.csv ] && [ ! -d raw/LL/neurosync ]; then \
	  $(A2F) -C . add-take --solver $(REAL)/testset.csv --audio $(REAL)/audio.wav --subset LL --actor LL \
	    --rig arkit52 --split test --take neurosync; fi
	@# the five FACEGOOD takes, when present, as subset FG of actor FG on their own 116-control rig
	@for n in 1 2 3 4 5; do if [ -f $(FG)/bs_value/bs_value_1114_2_0$$n.npy ] && [ ! -d raw/FG/1114_2_0$$n ]; then \
	  $(A2F) -C . add-take --solver $(FG)/bs_value/bs_value_1114_2_0$$n.npy --channel-names $(FG)/bs_name.npy \
	    --rig facegood116 --mouth $(FG_MOUTH) --fps 30 --audio $(FG)/wav/1114_2_0$$n.wav --subset FG --take 1114_2_0$$n \
	    || exit 1; fi; done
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
	$(PY) bench/ray_overhead.py
	$(PY) bench/scale.py

clean-workspace:
	rm -rf .a2f logs fixtures raw imported aligned features shards pretrained tuned models reports pipelines.lock catalog.yaml
