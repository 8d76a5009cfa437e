# pre-commit install: ruff lints and formats on each commit, the fast test tier runs before each push.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.14.0
    hooks:
      - id: ruff
      - id: ruff-format
  - repo: local
    hooks:
      - id: test-fast
        name: fast test tier (make test-fast)
        entry: make test-fast
        language: system
        pass_filenames: false
        stages: [pre-push]
