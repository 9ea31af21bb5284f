# The documentation site: the pages of docs/, the README as its home page, the model cards of the
# shipped policies, and the API reference (docs/api/*.md) generated from the docstrings by
# mkdocstrings. Build it with `make docs` (HTML in build/docs/); `mkdocs build --strict` fails on
# any warning, broken links between pages and to anchors included (tests/test_docs_build.py).
#
# This file lives in docs/api/ because MkDocs refuses a config file whose own folder is the docs
# folder, and the repository's top level has no room for it.
site_name: tipcue
site_description: A MuJoCo testbed for autonomous tip-and-cue Earth-observing constellations, with multi-agent RL
docs_dir: ..
site_dir: ../../build/docs
use_directory_urls: false   # the built HTML works when opened from disk, without a server
theme:
  name: readthedocs
  navigation_depth: 3

exclude_docs: |
  /api/mkdocs.yml
  /api/*.py
  __pycache__/
not_in_nav: |
  /data/**/*.md

hooks:
  - site_hooks.py

nav:
  - Home: index.md
  - Design: design.md
  - The environment: environment.md
  - Use it from your library: clients.md
  - Command line: cli.md
  - Physics: physics.md
  - Fidelity: fidelity.md
  - Training: training.md
  - The benchmark: benchmark.md
  - Results (baselines): results.md
  - Results (trained policies): results-trained.md
  - Flight-like scenarios: scenarios.md
  - Rendering: rendering.md
  - Performance: performance.md
  - Tests: testing.md
  - Shipped policies:
      - ring6: policies/ring6.md
      - ring6-mlp: policies/ring6-mlp.md
      - ring12: policies/ring12.md
      - string3: policies/string3.md
      - string6: policies/string6.md
      - general: policies/general.md
      - ring6-hotspots: policies/ring6-hotspots.md
      - ring6-cities: policies/ring6-cities.md
      - ring6-ground: policies/ring6-ground.md
      - ring6-land: policies/ring6-land.md
      - ring6-los: policies/ring6-los.md
      - ring6-los-relay-latency: policies/ring6-los-relay-latency.md
      - ring6-lossy: policies/ring6-lossy.md
  - Training scripts: train.md
  - API reference:
      - api/index.md
      - tipcue: api/tipcue.md
      - tipcue.env: api/env.md
      - tipcue.policies: api/policies.md
      - tipcue.rl: api/rl.md
      - tipcue.rllib: api/rllib.md
      - tipcue.benchmark: api/benchmark.md
      - tipcue.render: api/render.md
      - tipcue.mission: api/mission.md
      - tipcue.attitude: api/attitude.md
      - tipcue.orbit: api/orbit.md

validation:
  omitted_files: warn     # a page missing from the nav above fails the strict build
  not_found: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - toc:
      permalink: true
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}  # GitHub's anchors
  - tables
  - admonition
  - pymdownx.superfences

plugins:
  - search
  - autorefs
  - mkdocstrings:
      handlers:
        python:
          paths: [../..]
          options:
            extensions:
              - griffe_docstrings.py:MarkdownDocstrings
            docstring_style: auto
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            members_order: source
            show_if_no_docstring: true   # every public name, constants included
            filters: ["!^_"]
