# pre-commit install: the checks CI runs, on each commit (the tools come from the
# project's test extras, so the hook needs no network)
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types: [python]
      - id: import-graph
        name: docs/imports.md from the source
        entry: python docs/gen_imports.py
        language: system
        pass_filenames: false
        files: ^src/rrps/
      - id: command-reference
        name: docs/cli.md from the commands' --help
        entry: python docs/gen_cli.py
        language: system
        pass_filenames: false
        files: ^src/rrps/cli/
