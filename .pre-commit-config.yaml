# pre-commit install: the linter of .ci/run before each commit, with the version and the rules of pyproject.toml
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check
        language: python
        additional_dependencies: ["ruff==0.17.7"]
        types: [python]
        require_serial: true
