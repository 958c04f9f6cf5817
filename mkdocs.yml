site_name: redres
site_description: Redundancy resolution of kinematically redundant robots, parallel manipulators first.
repo_name: redres
docs_dir: docs
strict: true
theme:
  name: readthedocs
extra_css:
  - stylesheets/extra.css
nav:
  - Home: index.md
  - User guide:
      - Describing a robot: guide/robots.md
      - Idle freedoms: idle-freedoms.md
      - Gepetto's robots: gepetto.md
      - Tasks and configs: guide/tasks-and-configs.md
      - Plans: guide/plans.md
      - Command line: guide/cli.md
      - Running on drives: hardware.md
      - The 3-D viewer: viewer.md
      - Smoothing: smoothing.md
  - File formats: formats.md
  - Methods and units: methods.md
  - Spatial robots and task coordinates: spatial.md
  - Benchmarks: benchmarks.md
  - Adding a robot: adding-a-robot.md
  - Redundant serial arms: arms.md
  - Dependencies: dependencies.md
  - API reference: api.md
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false  # types live in the signatures' hints
            show_source: false
            show_root_heading: true
            members_order: source
            heading_level: 2
validation:
  nav:
    omitted_files: info  # a page not yet in the nav still builds
  links:
    not_found: warn
    anchors: warn
