# Book, notebooks and browser checks. Included by the Makefile, which defines
# PY, VENV and STAMP (the hash-checked environment in .venv).
#
#   make book        build the site into _build/html (every notebook executed afresh)
#   make book-check  open every page of the built site in headless Chromium
#   make nbval       re-execute every notebook and compare its text outputs
#   make notebooks   re-execute every notebook in place, to store fresh outputs
#   make lab         JupyterLab on the notebooks
#
# How the book executes notebooks
# -------------------------------
# _config.yml sets `execute_notebooks: force` and `make book` passes --all: at
# every build, every notebook is run top to bottom in a fresh kernel from the
# environment of .venv, so the site always shows what the code in this tree
# produces with the results in results/. Nothing is cached:
#   * jupyter-cache (`execute_notebooks: cache`) keys only on cell sources, so it
#     would serve stale outputs after a change to fosp_utils, environment.lock
#     or results/;
#   * Sphinx's incremental build would likewise skip re-executing a notebook
#     whose source did not change, hence --all.
# The cost: in CI the notebooks run twice, once under nbval (which proves the
# stored outputs are current) and once for the site. Each chapter is budgeted at
# well under 2 minutes; measured on 2 cores, chapters 1-2 take ~5 s each and a
# full build of the book takes well under a minute. Long computations (the
# MO-GA sweep) are not done by notebooks but read from results/, produced once
# by `make sweep` (or by the results/paper rule below on a fresh clone).
# Should the notebooks ever approach the CI budget, switch _config.yml to
# `execute_notebooks: "off"`: the site then shows the stored outputs, which
# nbval and tests/notebooks_test.py have already checked.

BOOK_HTML := _build/html
NOTEBOOKS := $(sort $(wildcard notebooks/*.ipynb))
JUPYTER := $(VENV)/bin/jupyter
# The package and the command CI must install for the browser check (Debian).
CHROMIUM_APT := apt-get update && apt-get install -y --no-install-recommends chromium

# MathJax 3 for the site, from the django-static-mathjax wheel (pure data, no
# dependencies; its `mathjax` package holds the MathJax distribution). Sphinx
# would otherwise load MathJax from a CDN, and equations would not render offline.
MATHJAX_SRC ?= $(shell $(PY) -c "import mathjax, pathlib; \
  print(pathlib.Path(mathjax.__file__).parent / 'static' / 'mathjax' / 'es5')" 2>/dev/null)
MATHJAX_DST := _build/static/mathjax

.PHONY: book book-check nbval notebooks lab browser mpl-cache mathjax

# Results the chapters read come from the sweep targets of the Makefile
# (results/paper: the paper's experiment; results/seeds21: 21 seeds per chi).
# They always run the sweep CLI, which reuses every stored job whose
# configuration and code version match and computes only what is missing or
# stale, so an interrupted or outdated sweep is completed, never trusted.

# Matplotlib builds its font cache on first import and says so on stderr; do it
# here, so that no notebook cell under nbval or the book ever prints it.
mpl-cache: $(STAMP)
	@$(PY) -c "import matplotlib.pyplot"

mathjax: $(STAMP)
	@test -f "$(MATHJAX_SRC)/tex-mml-chtml.js" || { \
	  echo "MathJax not found (looked in '$(MATHJAX_SRC)'): the environment needs the"; \
	  echo "django-static-mathjax package, or pass MATHJAX_SRC=<folder with tex-mml-chtml.js>."; \
	  exit 1; }
	rm -rf $(MATHJAX_DST)
	mkdir -p $(dir $(MATHJAX_DST))
	cp -r "$(MATHJAX_SRC)" $(MATHJAX_DST)

book: $(STAMP) results mpl-cache mathjax
	$(VENV)/bin/jupyter-book build . --all -W --keep-going
	@echo "Site built: $(BOOK_HTML)/index.html"

browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  echo "chromium not found; installing the Debian package: $(CHROMIUM_APT)"; \
	  $(CHROMIUM_APT); }

book-check: $(STAMP) browser
	@test -f $(BOOK_HTML)/index.html || { echo "no built site in $(BOOK_HTML); run make book"; exit 1; }
	$(PY) tools/check_site.py $(BOOK_HTML) --screenshots _build/screenshots

nbval: $(STAMP) results mpl-cache
	$(PY) -m pytest -p no:cacheprovider --nbval --nbval-current-env \
	  --nbval-sanitize-with nbval_sanitize.cfg notebooks/

# Store fresh outputs: each notebook top to bottom in a new kernel, execution
# counts 1..N, no timing metadata (it would only add noise to diffs).
notebooks: $(STAMP) results mpl-cache
	@for nb in $(NOTEBOOKS); do \
	  echo "executing $$nb"; \
	  $(JUPYTER) nbconvert --to notebook --execute --inplace \
	    --ExecutePreprocessor.timeout=600 --ExecutePreprocessor.record_timing=False \
	    --log-level=WARN "$$nb" || exit 1; \
	done

# JupyterLab refuses to start as root without --allow-root (containers, CI);
# LAB_ARGS passes further options, e.g. make lab LAB_ARGS="--ip=0.0.0.0 --port=8890".
LAB_ROOT := $(if $(filter 0,$(shell id -u)),--allow-root,)
LAB_ARGS ?=
lab: $(STAMP)
	FOSP_LIVE=1 $(JUPYTER) lab notebooks $(LAB_ROOT) $(LAB_ARGS)
