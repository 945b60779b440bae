# The documentation site: `make docs` builds it into site/ (offline, no network needed to build or
# to read it; open site/index.html). The Configuration and CLI pages are generated at build time
# from the config schemas and the argument parser (docs/hooks.py), so they cannot drift.
site_name: waistmodel
site_description: >-
  Motion capture to waist model, smooth rehabilitation trajectory and cable schedule for a
  cable-driven parallel waist rehabilitation robot
docs_dir: docs
site_dir: site
# plain file links, so that the built site works when opened from disk (file://)
use_directory_urls: false
strict: true
exclude_docs: |
  *.py

validation:
  omitted_files: warn # a page left out of the nav fails the strict build
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  links:
    not_found: warn

theme:
  name: material
  font: false # system fonts: nothing is fetched from a font service
  features:
    - navigation.top
    - navigation.footer
    - content.code.copy
    - toc.follow
  palette:
    - scheme: default
      primary: indigo

extra_css:
  - css/extra.css

plugins:
  - search

hooks:
  - docs/hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.superfences

nav:
  - Getting started: index.md
  - Your cohort: cohort.md
  - Inputs: inputs.md
  - Method: method.md
  - Outputs: outputs.md
  - Robot: robot.md
  - Configuration: configuration.md
  - Live check: live.md
  - CLI: cli.md
  - Troubleshooting: troubleshooting.md
  - Performance: performance.md
  - Development: development.md
