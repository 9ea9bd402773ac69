site_name: granflow
site_description: Event-driven simulation of rapid granular flows of inelastic rough disks (Campbell & Brennen 1985)
docs_dir: docs
site_dir: build/site   # build/ is git-ignored
strict: true

exclude_docs: |
  *.py
  __pycache__/

hooks:
  - docs/gen_reference.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

extra_css:
  - stylesheets/extra.css

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight:
      use_pygments: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            extensions:
              - docs/griffe_rst.py:RstToMarkdown
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            show_if_no_docstring: false

nav:
  - Home: index.md
  - User guide:
      - The model: model.md
      - Tutorial: tutorial.md
      - Configuration: configuration.md
      - Files: files.md
      - Command line: cli.md
  - API reference:
      - Overview: api/index.md
      - Simulation and state: api/simulation.md
      - Configuration: api/config.md
      - Running: api/runner.md
      - Errors: api/errors.md
      - Measurements: api/measure.md
      - Files (io): api/io.md
      - Collisions and geometry: api/physics.md
      - Analysis: api/analysis.md
      - Plots: api/plots.md
      - Validation: api/validate.md
      - Reproduction: api/reproduce.md
      - Sweeps: api/sweep.md
      - Theory: api/theory.md
  - Developers:
      - Architecture: architecture.md
      - Performance: performance.md
