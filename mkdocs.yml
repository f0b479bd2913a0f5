site_name: kinetrack
site_description: Encounter-based information propagation in multi-robot target tracking
strict: true
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
nav:
  - Getting started: index.md
  - Reading the output: reading-output.md
  - The model: model.md
  - How-to:
      - Design a team for a target error: howto/design-a-team.md
      - Mixed teams, several targets, lossy links: howto/team-options.md
      - Studies beyond the paper: howto/beyond-the-paper.md
      - Try a team on its floor plan: howto/floor-plans.md
      - Import your robots' logs: howto/import-logs.md
      - Replay logs where robots come and go: howto/come-and-go.md
      - Run a study on a Dask cluster: howto/dask-cluster.md
      - Read results with pandas, polars or DuckDB: howto/read-results.md
      - Reproduce the paper: howto/reproduce.md
  - Bad input and interrupted work: promises.md
  - Developing kinetrack: develop.md
  - Command line: cli.md
  - Python API: api.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
  - mkdocs-click
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 3
            merge_init_into_class: true
