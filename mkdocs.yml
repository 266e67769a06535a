site_name: srl_jax
site_description: Moment-minimising motion planning for wearable supernumerary robotic limbs, in JAX
docs_dir: docs
nav:
  - Home: index.md
  - The specification: spec.md
  - Modelling choices: model.md
  - Planners compared: planners.md
  - Performance: performance.md
  - Scaling: scaling.md
  - Loads in the hands: loads.md
  - A wearer who moves: trunk.md
  - Reliability: reliability.md
  - Architecture: architecture.md
  - API reference: api.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
            show_source: false
            members_order: source
            show_root_heading: true
