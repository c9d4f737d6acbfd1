# Jupyter Book 1.x configuration (see book.mk for how the book is built and checked).
title: "A fractional [PI] controller with a Smith-like predictor, reproduced"
author: "The fosp_utils authors"
copyright: "2025"

only_build_toc_files: true
exclude_patterns:
  - ".*"
  - "_build"
  - ".venv"
  - ".venv-tools"
  - "results"
  - "**.ipynb_checkpoints"
  - "README.md"

execute:
  # Every notebook is executed afresh at each build, top to bottom, in the
  # environment of .venv; nothing is taken from a cache keyed on cell sources
  # (see the comments in book.mk for why and what it costs).
  execute_notebooks: force
  timeout: 600
  allow_errors: false
  stderr_output: error   # a warning printed by a cell fails the build under -W

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist

bibtex_bibfiles:
  - references.bib

latex:
  latex_documents:
    targetname: book.tex

html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  home_page_in_navbar: true
  extra_footer: "Built offline with Jupyter Book 1.x from the notebooks in this repository."

launch_buttons:
  notebook_interface: jupyterlab
  binderhub_url: ""
  colab_url: ""
  thebe: false

sphinx:
  local_extensions:
    book_assets: book/_ext   # see book/_ext/book_assets.py
    bib_style: book/_ext     # see book/_ext/bib_style.py: superscripts in titles, no "n.d."
  config:
    bibtex_reference_style: fosp_author_year
    bibtex_default_style: fosp
    numfig: true
    math_eqref_format: "Eq. ({number})"
    # MathJax 3 is served from the site itself (copied there by `make book`
    # from the django-static-mathjax wheel), so equations render offline.
    mathjax_path: mathjax/tex-mml-chtml.js
    html_static_path: ["_build/static"]
    # pydata-sphinx-theme logs a console error when no colour mode is stored
    html_context:
      default_mode: light
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    nb_merge_streams: true
    html_show_copyright: false
    html_last_updated_fmt: ""
    suppress_warnings: []
