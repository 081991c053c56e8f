# Jupyter Book 1.x configuration.  The book's source root is the REPOSITORY ROOT
# (so notebooks/ is used in place, not copied); build it with `make book`, i.e.
#   jupyter-book build . --config book/_config.yml --toc book/_toc.yml --path-output book --all -W -n
# All paths below are relative to the repository root.
title: "mobman: regular Jacobian motion planning for mobile manipulators"
author: mobman developers
copyright: "2026"

only_build_toc_files: true
exclude_patterns:
  - .venv
  - .git
  - .ci
  - .pytest_cache
  - .mobman-cache
  - "**/.ipynb_checkpoints"
  - "**/__pycache__"
  - "*.egg-info"
  - book/_build
  - book/AUTHORING.md
  - environment
  - figures
  - mobman
  - tests
  - README.md

execute:
  execute_notebooks: force   # every build re-runs every notebook
  allow_errors: false        # an exception in a cell fails the build
  timeout: 600               # seconds per cell

parse:
  myst_enable_extensions:
    - amsmath
    - colon_fence
    - deflist
    - dollarmath

bibtex_bibfiles:
  - book/references.bib

# No launch/repository/edit buttons: they would need a public URL.
launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  jupyterhub_url: ""
  colab_url: ""
  thebe: false
html:
  use_repository_button: false
  use_issues_button: false
  use_edit_page_button: false
  use_multitoc_numbering: true

sphinx:
  config:
    numfig: true
    math_numfig: true
    math_eqref_format: "({number})"
    # MathJax is loaded by the reader's browser from this URL (Sphinx's default,
    # pinned to MathJax 3 here); the build itself downloads nothing.
    mathjax_path: https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
    # in-text citations carry the same labels as the reference list, e.g. [TJ02]
    bibtex_reference_style: label
