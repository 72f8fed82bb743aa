site_name: delta-pin
site_description: Exact closed-chain Delta robot dynamics through Pinocchio, and a checkable reproduction of a sliding-mode virtual sensor
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Tutorials:
      - A first study: tutorials/first-study.md
      - Writing your own controller: tutorials/own-controller.md
      - Validating a disturbance estimate: tutorials/validate-a-log.md
      - Identifying a robot: tutorials/identify-a-robot.md
      - Tuning on an equal budget: tutorials/tune-a-controller.md
  - How-to:
      - When something goes wrong: how-to/when-something-goes-wrong.md
      - Seeing a run in 3D: how-to/see-a-run.md
      - Running a controller on a robot: deploy.md
      - Developing delta-pin: how-to/develop.md
  - Explanations:
      - Reading the paper: reading-the-paper.md
      - Conventions: conventions.md
      - Pinocchio's closed-loop API: pinocchio-notes.md
      - The layout: explanation/layout.md
      - The model: explanation/model.md
      - The reproduction: explanation/reproduction.md
      - The simulator: explanation/simulator.md
      - Studies, what a file holds: explanation/studies.md
      - The comparison study: explanation/comparison-study.md
      - The validator: explanation/validation.md
      - Identification: explanation/identification.md
      - A real robot in the loop: explanation/real-robot.md
      - Equal-budget tuning: explanation/tuning.md
      - Choices where the paper is silent: explanation/choices.md
  - Reference:
      - The command line: reference/command-line.md
      - Controller kinds: reference/controller-kinds.md
      - Named controllers: reference/named-controllers.md
      - A study's factors: reference/study-factors.md
      - Integration schemes: reference/integration-schemes.md
      - The peer engines: reference/peer-engines.md
      - API, the robot: reference/api/robot.md
      - API, controllers and observers: reference/api/controllers.md
      - API, simulation: reference/api/simulation.md
      - API, analysis and reports: reference/api/analysis.md
      - API, studies: reference/api/studies.md
  - History:
      - Benchmark runs: history/speed.md
      - Targets: history/targets.md
      - Mutation testing: history/mutation.md
      - Mutation runs before 2026-12-18: history/mutation-before-2026-12-18.md
