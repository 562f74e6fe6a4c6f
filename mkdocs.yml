site_name: jaxgrasp
site_description: Differentiable robot kinematics and grasping research in JAX
repo_name: jaxgrasp
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # "d, a, alpha: ..." documents parameters together; types are in the signatures
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            members_order: source
            show_root_heading: true
            heading_level: 2
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
nav:
  - Home: index.md
  - Kinematics and IK: kinematics.md
  - Robots: robots.md
  - Bring your own robot: own-robot.md
  - IK MLP (paper D): ik-mlp.md
  - Collaborative assembly (paper D): assembly.md
  - Perception (papers A and C): perception.md
  - Learned detection: detection.md
  - Segmentation (paper C): segmentation.md
  - Grasping (papers B and C): grasping.md
  - Learning from demonstration (paper B): learning-from-demonstration.md
  - Action learning (paper A): action-learning.md
  - RL baseline: rl-baseline.md
  - Scale-out (several devices): scale-out.md
  - Sweeps (grid, optuna, Ray Tune): sweeps.md
  - Benchmarks: benchmarks.md
  - Reproducibility: reproducibility.md
  - Running on a GPU: gpu.md
  - Testing: testing.md
  - Architecture: architecture.md
  - API reference: api.md
