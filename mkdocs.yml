site_name: initiative
site_description: Build and evaluate proactive household robots in a closed loop with a simulated person.
docs_dir: docs
strict: true
# the published report's cell store (initiative reproduce --reuse), not pages
exclude_docs: |
  results/cells/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.tabbed:
      alternate_style: true

hooks:
  - scripts/mkdocs_hooks.py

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
            show_signature_annotations: true
            members_order: source
            separate_signature: true
            filters: ["!^_"]
            show_if_no_docstring: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

not_in_nav: |
  /reference/results.schema.json

nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - How-to:
      - Use an LLM endpoint: howto/llm-endpoint.md
      - Run a local LLM (llama.cpp, vLLM, Ollama): howto/local-llm.md
      - Generated households and scenarios: howto/generated-households.md
      - Sweeps on a Ray cluster: howto/ray-sweeps.md
      - Save and load checkpoints: howto/checkpoints.md
      - Check a published figure (seeds, verify): howto/reproduce-a-figure.md
  - Explanation:
      - The closed loop and its protocols: loop.md
      - Metrics: metrics.md
      - GAP: gap.md
      - Baselines and offline evaluation: baselines.md
      - Baselines with the reference's knobs: baselines-harness.md
      - Generated households: generated.md
      - LLMs and the simulated person: llm.md
      - How much is left, and how fast robots adapt: ceiling.md
      - What a robot can reach, and how it is checked: isolation.md
  - Reference:
      - Command line: reference/cli.md
      - Robot API: reference/api.md
      - Robot and user options: reference/robot-options.md
      - results.json: reference/results.md
      - Data formats: reference/data-format.md
      - Sweep files: reference/sweep-yaml.md
      - Output folders and input checks: outputs.md
  - Results:
      - The paper's tables, reproduced: results/report.md
      - Generated households (held-out seeds): results/generated/report.md
      - Adaptation and the person's noise (held-out households): results/beyond/beyond.md
  - Appendix:
      - Where every figure comes from: appendix/figures.md
      - Changelog and history: changelog.md
      - GAP tuning history: appendix/gap-tuning.md
      - Baselines development results: appendix/baselines-results.md
      - Generated households beside HOMER+: appendix/generated-stats.md
      - "Routine oracle: settings on tuning households": tuning/routine_oracle.md
      - "Routine oracle: threshold and horizon on tuning households": tuning/routine_oracle_horizon.md
