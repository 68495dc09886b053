# The documentation site: `make docs` builds it into site/ (open site/index.html);
# `make test` builds it with warnings as errors before running the tests.
site_name: auv3d
site_description: Deep-RL control of autonomous underwater vehicles, batched and compiled.
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false  # site/index.html and its links work from the file system too

# Broken links and anchors between pages fail the strict build.
validation:
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

theme:
  name: material
  font: false  # system fonts: no request to a font CDN, the site works offline
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo

markdown_extensions:
  - admonition
  - attr_list  # explicit heading ids: docs/model.md#s10.3 is spec §10.3
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true

nav:
  - Home: index.md
  - The model: model.md
  - Scenarios: scenarios.md
  - Conventions: conventions.md
  - Environments: environments.md
  - Vector environments: vector.md
  - Sensing and navigation: sensing.md
  - Decisions: decisions.md
  - Architecture: architecture.md
  - API reference:
      - Overview: api/index.md
      - auv3d.common: api/common.md
      - auv3d.vehicle: api/vehicle.md
      - auv3d.world: api/world.md
      - auv3d.sensors: api/sensors.md
      - auv3d.sim: api/sim.md
      - auv3d.control: api/control.md
      - auv3d.envs: api/envs.md
      - auv3d.policies: api/policies.md
      - auv3d.analysis: api/analysis.md
      - auv3d.training: api/training.md
      - auv3d.studies: api/studies.md
      - auv3d.cli: api/cli.md
