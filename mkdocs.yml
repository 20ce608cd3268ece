site_name: a2f
site_description: Facial-capture sessions to training data and speech-driven face animation
docs_dir: docs
strict: true
theme:
  name: material
  features: [navigation.sections, navigation.top, content.code.copy, search.highlight]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
exclude_docs: |
  gen_reference.py
nav:
  - Home: index.md
  - Tutorial:
      - From make demo to the report: tutorial/demo.md
      - Your own rig and takes: tutorial/own-rig.md
  - How-to:
      - Add a day's takes and check them: howto/daily-takes.md
      - QA gates and accepting a take: howto/qa-gates.md
      - Compare runs: howto/compare-runs.md
      - Run a DVC repository: howto/dvc.md
      - Capture with an iPhone: howto/iphone.md
      - Scale out with Ray and S3: howto/scale-out.md
      - Train on a GPU or several nodes: howto/gpu-training.md
      - Export and stream a model: howto/export-stream.md
      - Recover from a crash: howto/recover.md
  - Concepts:
      - Data flow and stages: concepts/data-flow.md
      - A take's records: concepts/take-records.md
      - Alignment: concepts/alignment.md
      - Shards and splits: concepts/shards-splits.md
      - Models, training, evaluation: concepts/models.md
      - What "up to date" means: concepts/up-to-date.md
      - Guarantees (kill, full disk, two commands): concepts/guarantees.md
  - Reference:
      - Overview: reference/index.md
      - CLI: reference/cli.md
      - params.yaml: reference/params.md
      - pipelines.yaml: reference/pipelines.md
      - File formats: reference/formats.md
      - Python API: reference/api.md
  - Benchmarks: benchmarks.md
  - Changelog: changelog.md
markdown_extensions:
  - admonition
  - tables
  - toc: {permalink: true}
  - pymdownx.highlight
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
  - pymdownx.snippets: {base_path: ["."], check_paths: true}
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options: {show_source: false, show_root_heading: false, members_order: source}
