# `pre-commit install` runs ruff on each commit, as CI (.ci/run) does: `ruff check` only (the
# project does not use ruff format). The hook uses the ruff of the environment (the test extra
# installs it), so the commit check and CI run the same version.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
