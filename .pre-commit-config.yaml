# pre-commit install   (then the hooks run on the files of each commit; pre-commit run --all-files runs them all)
# ruff and ruff-format read their settings from pyproject.toml ([tool.ruff]); the notebooks' .ipynb files are
# built from their percent sources (python3 dev.py notebook), so the hooks check the sources, not the outputs.
# The ruff and mypy hooks report the lint and type findings still to be fixed (CONTRIBUTING.md, "Lint and types").
exclude: ^data_synth/example/

ci:
  autoupdate_commit_msg: "Pre-commit hooks: update to their newest releases"
  autofix_commit_msg: "Style: fixes by the pre-commit hooks"
  autoupdate_schedule: monthly
repos:
  - repo: https://github.com/pre-commit/pre-commit-hooks
    rev: v6.0.0
    hooks:
      - id: check-added-large-files
        args: [--maxkb=2000]
      - id: check-case-conflict
      - id: check-merge-conflict
      - id: check-symlinks
      - id: check-toml
      - id: check-yaml
      - id: debug-statements
      - id: end-of-file-fixer
        exclude: \.ipynb$
      - id: mixed-line-ending
      - id: name-tests-test
        args: [--pytest-test-first]
        exclude: ^tests/(conftest|g4_files|headless_chromium|rl_small_case|teaching_counts|tracker_tables)\.py$
      - id: trailing-whitespace
        exclude: \.ipynb$

  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8
    hooks:
      - id: ruff-check
        args: [--show-fixes]
        types_or: [python, pyi]
      - id: ruff-format
        types_or: [python, pyi, markdown]

  - repo: https://github.com/pre-commit/pygrep-hooks
    rev: v1.10.0
    hooks:
      - id: rst-backticks
      - id: rst-directive-colons
      - id: rst-inline-touching-normal

  - repo: https://github.com/pre-commit/mirrors-mypy
    rev: v2.5.0
    hooks:
      - id: mypy
        files: ^(stgmm_lib|data_synth)/
        args: [--ignore-missing-imports]
        additional_dependencies: [numpy, pandas-stubs, types-tabulate]

  - repo: https://github.com/hukkin/mdformat
    rev: 1.0.0
    hooks:
      - id: mdformat
        args: [--wrap=keep]
        additional_dependencies: [mdformat-gfm]

  - repo: https://github.com/codespell-project/codespell
    rev: v2.4.3
    hooks:
      - id: codespell
        args: [--ignore-words-list, "nd,ans,te,fo,ser,ths,ot,ue,hist,fro,mape,nin,wth,ba"]
        exclude: \.(ipynb|csv)$
