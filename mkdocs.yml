site_name: dwmr
site_description: A MuJoCo testbed for discrete-time path tracking of a differential-drive mobile robot
docs_dir: docs
strict: true
# the studies' generated tables are included into their pages (pymdownx.snippets), not pages of their own
exclude_docs: |
  results/**/*.md
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            show_source: false
            docstring_style: google
            show_root_heading: true
            members_order: source
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Numbers and their spread: numbers.md
  - Using dwmr:
      - The run directory: guide/run-directory.md
      - Your files are safe: guide/safety.md
      - Paths: guide/paths.md
      - Viewing and live view: guide/viewing.md
      - Video: guide/video.md
      - Your own controller or robot: guide/extending.md
      - Experiments from files: guide/configs.md
      - Gymnasium: guide/gymnasium.md
      - Sweeps and speed: sweeps.md
  - The prototype:
      - The MuJoCo prototype: prototype.md
      - The model folder: model.md
      - The drive and exact_drive: drive.md
  - The paper:
      - Reading the paper into code: paper/reading.md
      - Errata: paper/errata.md
      - Observations (Figs. 7-9): paper/observations.md
  - Studies:
      - Sampling period: studies/sampling-period.md
      - Trackers: studies/trackers.md
      - Robustness: studies/robustness.md
      - Odometry calibration: studies/calibration.md
  - Development:
      - Testing: testing.md
      - Architecture: architecture.md
      - API: api.md
