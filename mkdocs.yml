site_name: dp-positioning
site_description: Constrained dynamic positioning with control allocation (Perez & Donaire) as a ROS 2 Jazzy node graph in Python
docs_dir: docs
site_dir: build/docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
  - pymdownx.snippets:
      base_path: [docs, .]
      check_paths: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src, dp_graph, dp_control, dp_sim, dp_bringup, dp_analysis, dp_console]
          options:
            docstring_style: google
            show_submodules: true
            show_source: false
            members_order: source
            heading_level: 2
            show_root_heading: false
            filters: ["!^_"]
exclude_docs: |
  generated/*.md
nav:
  - Home: index.md
  - Installation: install.md
  - Running it: running.md
  - Scenario and vehicle files: scenarios.md
  - The graph: graph.md
  - Allocation: allocation.md
  - Fault detection: fault-detection.md
  - Identification and tuning: identification-tuning.md
  - At sea: at-sea.md
  - Capability: capability.md
  - The operator console: console.md
  - Deployment and reliability: deployment.md
  - Performance: performance.md
  - The benchmark: bench.md
  - The paper: paper.md
  - Paper runs: paper-results.md
  - API reference:
      - dp_core: api/dp_core.md
      - dp_graph: api/dp_graph.md
      - dp_control: api/dp_control.md
      - dp_sim: api/dp_sim.md
      - dp_bringup: api/dp_bringup.md
      - dp_analysis: api/dp_analysis.md
      - dp_console: api/dp_console.md
