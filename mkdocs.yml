# The docs site: `make docs` (or `.venv/bin/mkdocs build --strict`) builds it into site/.
# Source in docs/; the API reference is read from the docstrings by mkdocstrings (static
# analysis with griffe: nothing is imported, so no pybullet, torch or network is needed).
site_name: VRGrasp
site_description: >-
  Learning and benchmarking 6-DoF robotic grasping: the VRGrasp-v0 pybullet environment,
  procedural objects, the DGGN geometry-aware grasp critic, planners and RL.
docs_dir: docs
site_dir: site
strict: true
# docs/benchmarks/ holds the standing figures' JSON records: pages link them, and they are
# copied into the site as they are.

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  font: false  # the system's fonts: the built site makes no request to a font server
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: Dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: Light mode

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      # Paths are relative to the repository root (mkdocs runs there). A missing file is an
      # empty include, not an error: the changelog page builds before CHANGELOG.md exists.
      base_path: ["."]
      check_paths: false

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_options:
              # The code's style puts types in signatures; an unannotated parameter is reported
              # in review, not a build failure.
              warn_missing_types: false
              warn_unknown_params: true
            show_if_no_docstring: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            merge_init_into_class: true
            docstring_section_style: table

nav:
  - Home: index.md
  - Guides:
      - The environment: env.md
      - Objects: objects.md
      - Your own objects: own_objects.md
      - The dataset: dataset.md
      - The critic: critic.md
      - Planning grasps: planning.md
      - Reinforcement learning: rl.md
      - Cameras and real frames: cameras.md
      - Clutter removal: clutter.md
      - The VGN peer: vgn.md
      - Extending VRGrasp: extending.md
  - Results:
      - Grasp success: grasp_success.md
      - Clutter removal: clutter_results.md
      - "Critic: Tables I/II": critic_results.md
      - "Critic: the generalist": generalist/critic_results.md
      - "Critic: the refined critic": refined/critic_results.md
      - Cameras: cameras_results.md
      - RL: rl_results.md
      - Throughput: throughput.md
  - Background:
      - The critic's design: critic_design.md
      - What pybullet does: physics_notes.md
  - API reference:
      - grasp_env: api/grasp_env.md
      - critic: api/critic.md
      - agents: api/agents.md
      - agents.rl: api/agents_rl.md
      - agents.vgn: api/agents_vgn.md
  - Changelog: changelog.md
