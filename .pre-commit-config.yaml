# pre-commit install  -> runs before every commit (the same check as .ci/run's lint step)
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: python -m ruff check --force-exclude
        language: system
        types: [python]
