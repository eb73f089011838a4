site_name: rrps
site_description: Planning parallel mechanisms through Type-2 singularities, with a certificate
docs_dir: docs
strict: true
exclude_docs: |
  gen_cli.py
  examples/
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            force_inspection: true   # the docstrings rrps._doc.shared fills in at import
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            heading_level: 3
            members_order: source
            filters: ["!^_"]
nav:
  - Home: index.md
  - Getting started:
      - Installation: install.md
      - Tutorial: tutorial.md
      - Units and conventions: conventions.md
  - Using rrps:
      - The command line: commands.md
      - Planning a crossing: planning.md
      - Closed loop: closed-loop.md
      - Python: python.md
      - Design sweeps: sweeps.md
      - The report: report.md
  - Results:
      - What rrps finds in the paper: findings.md
      - The convex planner: planner.md
  - Reference:
      - Command reference: cli.md
      - "API: the mechanism": api/model.md
      - "API: singularities": api/singularity.md
      - "API: dynamics": api/dynamics.md
      - "API: planning": api/planning.md
      - "API: MuJoCo and control": api/verify.md
      - "API: report and figures": api/report.md
      - "API: support": api/support.md
  - Developers:
      - Architecture: architecture.md
      - Import graph: imports.md
      - The mechanism's walk: walk.md
      - Development: development.md
