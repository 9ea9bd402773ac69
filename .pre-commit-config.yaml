# pre-commit install   (then these run on every commit; `pre-commit run -a` on the tree)
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
      - id: numba-cache-keys
        name: numba cache keys (tests/cache_keys.py)
        entry: python tests/cache_keys.py
        language: system
        files: ^src/granflow/.*\.py$
        pass_filenames: false
      - id: mypy
        name: mypy (public API)
        entry: mypy
        language: system
        files: ^src/granflow/.*\.py$
        pass_filenames: false
