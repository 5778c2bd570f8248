# The documentation site: `mkdocs build --strict` (tests/test_docs.py runs it).
# Nothing is fetched at build or view time: no social or privacy plugin, no web fonts,
# pictures are PNGs made by commands in the repository (benchmarks/doc_images.py; the grip
# controller's learning curve by `bench train grip`).
site_name: dfgrasp
site_description: A MuJoCo benchmark for damage-free robotic grasping of delicate produce
docs_dir: docs
strict: true
exclude_docs: |
  *.py
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            show_symbol_type_heading: true
            members_order: source
            docstring_style: google
            show_if_no_docstring: false
            filters: ["!^_"]
hooks:
  - docs/gen_cli.py
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The pipeline, stage by stage: concepts/pipeline.md
      - Force laws and F_min: concepts/force-laws.md
      - Metrics and the paper's tables: concepts/metrics.md
      - Where this departs from the paper: concepts/departures.md
      - Contact recipe: physics_recipe.md
      - Perception box figures: perception.md
  - How-to guides:
      - Real LLMs and servers: guides/llms.md
      - Your own produce: guides/produce.md
      - Your own policy and the environment: guides/policy.md
      - Methods, force laws, suites: guides/suites.md
      - Watching episodes in rerun: guides/recording.md
      - Learned stages: guides/learned.md
      - Deformable produce: guides/deformable.md
      - Scaling out on Ray: guides/ray.md
      - CI regression: guides/ci.md
      - When things go wrong: guides/troubleshooting.md
  - Results:
      - Every table and its command: results/index.md
      - Learned volume: learned_volume.md
      - Learned grasp: learned_grasp.md
      - Learned grip controller: results/grip.md
      - Deformable produce and the damage model: damage_model.md
      - Scaling figures: scaling.md
  - Reference:
      - Command line: reference/cli.md
      - Python API: reference/api.md
  - Architecture: architecture.md
