# The documentation site: `mkdocs build --strict` (tests/test_docs_site.py runs it).
site_name: tiwfs
site_description: Design and tolerancing toolkit for telescope-interferometer wavefront sensors
docs_dir: docs
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/api_paths.py
  # MathJax copied into the site (no CDN): the maths renders offline.
  - docs/hooks/mathjax_local.py
strict: true
theme:
  name: material
  # The system's fonts, not Google's: the built site loads nothing from elsewhere.
  font: false
  features:
    - navigation.sections
nav:
  - Home: index.md
  - Guides:
      - Retrieval methods: methods.md
      - Noise: noise.md
      - Ray tracing: raytrace.md
      - Configurations: configurations.md
      - Tolerancing: tolerancing.md
      - Reports: reports.md
      - Conventions: conventions.md
      - Architecture: architecture.md
      - The paper's cases: paper.md
      - Deconvolution: deconvolution.md
      - Beside other sensors: comparison.md
      - Shack-Hartmann: comparison_shack_hartmann.md
      - Design optimisation: optimization.md
  - Tutorials:
      - A layout trade: tutorials/trade.md
      - A tolerance study: tutorials/tolerance.md
      - An achromatic reference lens: tutorials/optimize.md
  - API reference:
      - tiwfs.optics: api/optics.md
      - tiwfs.optics.raytrace: api/raytrace.md
      - tiwfs.configurations: api/configurations.md
      - tiwfs.analysis: api/analysis.md
      - tiwfs.analysis.optimization: api/optimization.md
markdown_extensions:
  - toc:
      # GitHub's heading anchors: the guides link each other with them (conventions.md#1-units).
      slugify: !!python/object/apply:pymdownx.slugs.slugify
        kwds:
          case: lower
  - tables
  - attr_list
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-mml-chtml.js
plugins:
  - search
  - markdown-exec
  - mkdocstrings:
      handlers:
        python:
          # build/api-paths/tiwfs: links made by docs/hooks/api_paths.py (the package-dir layout).
          paths: [build/api-paths]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
