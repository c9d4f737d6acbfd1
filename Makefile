# All targets run inside .venv, created from environment.lock (hash-checked).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: setup test check lint bench lock clean

setup: $(STAMP)

# Re-created only when the lock or the package metadata change.
$(STAMP): environment.lock pyproject.toml
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --require-hashes --no-deps -r environment.lock > $(VENV)/pip.log 2>&1 || (tail -40 $(VENV)/pip.log; exit 1)
	$(VENV)/bin/pip install --no-deps --no-build-isolation -e . >> $(VENV)/pip.log 2>&1 || (tail -40 $(VENV)/pip.log; exit 1)
	$(PY) -c "import fosp_utils, numpy, scipy, control, deap, moocore"
	touch $@

lint: $(STAMP)
	$(PY) -m ruff check fosp_utils tests benchmarks tools

# Unit and oracle tests; every notebook re-executed and compared (nbval); the
# site built offline and every page checked in headless Chromium.
test: lint
	$(PY) -m pytest
	$(MAKE) --no-print-directory nbval
	$(MAKE) --no-print-directory book
	$(MAKE) --no-print-directory book-check

# The fast tier for development: ruff, then every test not marked slow, on two
# workers (pytest-xdist). `make test` stays the full run that CI calls.
check: lint
	$(PY) -m pytest -q -m "not slow" -n 2

bench: $(STAMP)
	$(PY) benchmarks/bench_evaluate.py

# Compile requirements.in into the hash-pinned lock (needs uv; fetched into a tool venv).
lock:
	$(PYTHON) -m venv .venv-tools
	.venv-tools/bin/pip install --quiet uv
	UV_PYTHON_DOWNLOADS=never .venv-tools/bin/uv pip compile requirements.in --upgrade \
	  --generate-hashes --python-version 3.11.7 --no-emit-index-url --no-emit-find-links \
	  -o environment.lock

clean:
	rm -rf $(VENV) .venv-tools _build .pytest_cache .ruff_cache .hypothesis

# Book, notebooks and browser checks live in book.mk; the sweep CLI in fosp_utils.
-include book.mk

# The paper's experiment (9 chi, one seed) and the 21-seed study. Both resume:
# stored jobs with matching configuration and code are reused.
.PHONY: sweep sweep-seeds sweep-mutation results
sweep: $(STAMP)
	$(PY) -m fosp_utils sweep --out results/paper $(SWEEP_ARGS)

sweep-seeds: $(STAMP)
	$(PY) -m fosp_utils sweep --seeds 21 --out results/seeds21 $(SWEEP_ARGS)

# The other reading of the paper's mutation setting (chapter 5).
sweep-mutation: $(STAMP)
	$(PY) -m fosp_utils sweep --seeds 21 --chi 0.6 1.0 1.4 --mutation uniform \
	  --mutation-rate 0.05 --out results/mutation-uniform $(SWEEP_ARGS)

# The chapter "Your plant": identify data/step_test.csv, tune it (4 chi, 2 seeds,
# population 30, 20 generations), choose the knee, report into results/your-plant.
# Resumes like the sweeps.
.PHONY: your-plant
your-plant: $(STAMP)
	$(PY) -m fosp_utils tune examples/your_plant.toml --out results/your-plant $(SWEEP_ARGS)
# The study across the class (chapter "Across the class"): five plant orders,
# T = 20 s, the scenario's times scaled by n/4 (fosp_utils/classstudy.py; the
# arguments are checked against it by tests/classstudy_test.py). Results go
# under $(FOSP_RESULTS) if set, else results/. A few minutes on two cores.
CLASS_OUT = $(or $(FOSP_RESULTS),results)/class
CLASS_SEEDS = --chi 0.4 0.8 1 1.2 1.6 --seeds 5
.PHONY: sweep-class
sweep-class: $(STAMP)
	$(PY) -m fosp_utils sweep --plant 1,20,3 --t-r 3.75 --t-d 375 --t-end 750 $(CLASS_SEEDS) --out $(CLASS_OUT)/n3 $(SWEEP_ARGS)
	$(PY) -m fosp_utils sweep --plant 1,20,4.5 --t-r 5.625 --t-d 562.5 --t-end 1125 $(CLASS_SEEDS) --out $(CLASS_OUT)/n4.5 $(SWEEP_ARGS)
	$(PY) -m fosp_utils sweep --plant 1,20,5 --t-r 6.25 --t-d 625 --t-end 1250 $(CLASS_SEEDS) --out $(CLASS_OUT)/n5 $(SWEEP_ARGS)
	$(PY) -m fosp_utils sweep --plant 1,20,6 --t-r 7.5 --t-d 750 --t-end 1500 $(CLASS_SEEDS) --out $(CLASS_OUT)/n6 $(SWEEP_ARGS)
	$(PY) -m fosp_utils sweep --plant 1,20,8 --t-r 10 --t-d 1000 --t-end 2000 $(CLASS_SEEDS) --out $(CLASS_OUT)/n8 $(SWEEP_ARGS)

results: sweep sweep-seeds sweep-mutation your-plant sweep-class sweep-converge sweep-deviation \
  sweep-approx

# Chapter 5b (issue 13 sec. 4-6): convergence, the deviation objective, the
# approximated loop. Sized to fit together in about 6 minutes on two quiet
# cores (2026-12-15); 3.6 minutes since the speed-ups of 2026-12-18. The
# chapter states the sizes and why. Results go under $(FOSP_RESULTS) if set,
# else results/.
RESULTS ?= $(or $(FOSP_RESULTS),results)
CONVERGE_ARGS := --chi 0.6 1.0 1.4 --seeds 3
.PHONY: sweep-converge sweep-deviation sweep-approx
sweep-converge: $(STAMP)
	$(PY) -m fosp_utils sweep $(CONVERGE_ARGS) --gens 100 --out $(RESULTS)/converge $(SWEEP_ARGS)
	$(PY) -m fosp_utils sweep $(CONVERGE_ARGS) --gens 100 --engine nsga2 \
	  --out $(RESULTS)/converge $(SWEEP_ARGS)
	$(PY) -m fosp_utils sweep $(CONVERGE_ARGS) --engine nsga2 --out $(RESULTS)/converge $(SWEEP_ARGS)

sweep-deviation: $(STAMP)
	$(PY) -m fosp_utils sweep --objective deviation --chi 0.2 0.6 1.0 1.4 1.8 --seeds 7 \
	  --out $(RESULTS)/deviation $(SWEEP_ARGS)

sweep-approx: $(STAMP)
	$(PY) -m fosp_utils sweep --method approx --approx oustaloup:1e-3:1e3:5 \
	  --chi 0.6 1.0 1.4 --seeds 5 --out $(RESULTS)/approx $(SWEEP_ARGS)
	$(PY) -m fosp_utils sweep --method approx --chi 0.6 1.0 1.4 --seeds 3 \
	  --out $(RESULTS)/approx $(SWEEP_ARGS)

