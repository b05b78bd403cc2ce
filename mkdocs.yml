# Documentation site: `make docs` (mkdocs build --strict). Pages are in docs/.
site_name: rwsteer
site_description: Haptic steer-by-wire hand-wheel controller design for rear-wheel-steered machines
docs_dir: docs
site_dir: build/site
strict: true
use_directory_urls: false

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

hooks:
  - tools/mkdocs_hooks.py

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The main study: study.md
  - Theory:
      - Models: models.md
      - Conventions: conventions.md
      - Glossary: glossary.md
      - Designs: designs.md
      - Errata: errata.md
      - Where the linear model holds: validity.md
      - Limitations: limitations.md
  - How-to:
      - Your own machine and region: howto-own-machine.md
      - Reference vehicle: reference-vehicle.md
      - Exporting to C: export-c.md
      - The ECU controller: ecu.md
      - Testing your designs: testing.md
  - Architecture: architecture.md
  - Bibliography: bibliography.md
  - API reference:
      - rwsteer.models: api/models.md
      - rwsteer.design: api/design.md
      - rwsteer.studies: api/studies.md
      - rwsteer.testing: api/testing.md
      - rwsteer.errors: api/errors.md
  - Changelog: changelog.md

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  nav:
    omitted_files: warn
    not_found: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

extra_javascript:
  - javascripts/mathjax.js
  # Rendered in the reader's browser; the build itself needs no network.
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [build/api-src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: public
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            heading_level: 2
            show_if_no_docstring: true
