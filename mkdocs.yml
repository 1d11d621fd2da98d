# The documentation site: `mkdocs serve` (live preview) or `mkdocs build --strict` (what
# tests/test_docs_site.py runs). Nothing is fetched at build or view time: no remote fonts,
# scripts or analytics.
site_name: acsf_torchrl
site_description: TorchRL components for Actor-Critic Successor Features (SF-SAC)
docs_dir: docs
site_dir: site
strict: true
validation:  # broken links and anchors fail the strict build
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
use_directory_urls: false  # the built site also works from file:// without a server

theme:
  name: material
  font: false  # system fonts: no request to Google Fonts
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight

exclude_docs: |
  examples/__pycache__/
  sacloss_migration.md

hooks:
  - docs_hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_symbol_type_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: true  # constants (keys, goal sets) have none
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false

nav:
  - Home: index.md
  - Concepts: concepts.md
  - SF-SAC in your own TorchRL agent: own_agent.md
  - Recipes:
      - recipes/index.md
      - Multi-goal reacher: recipes/multigoal_reacher.md
      - Meta-World multi-task: recipes/metaworld_multitask.md
      - Pretraining phi and w: recipes/pretrain_features.md
      - Transfer on the reacher: recipes/transfer_reacher.md
      - Transfer on Meta-World: recipes/transfer_metaworld.md
      - HalfCheetah, one agent over w: recipes/halfcheetah_sfsac.md
      - "Past one process: workers, Ray, memmap": recipes/cluster.md
  - Results:
      - Our numbers beside the paper's: paper.md
      - Learning: results/learning.md
      - Critic accuracy: results/critic_accuracy.md
      - Success per goal: results/per_goal.md
      - Reward fit: results/reward_fit.md
      - Decomposition: results/decomposition.md
      - Decomposition (large pretraining): results/decomposition_reacher_large.md
      - Transfer, the recipe default (eq. 8 rescaled): results/transfer_rescaled.md
      - Transfer, the recipe default, seed 4: results/transfer_rescaled_seed4.md
      - Transfer, the raw-feature default: results/transfer.md
      - Transfer, the default's seed 1: results/transfer_seed1.md
      - Transfer, standardised features: results/transfer_std.md
      - Transfer, with LayerNorm in the critic: results/transfer_her_ln.md
      - Transfer, with LayerNorm, seed 1: results/transfer_her_ln_seed1.md
      - Transfer, without HER: results/transfer_goal_base.md
      - Transfer, the default before that: results/transfer_stdin_dropc.md
      - Transfer, GPI with 32 sampled actions: results/transfer_samples32.md
      - Transfer, the critic on raw inputs: results/transfer_raw_inputs.md
      - Transfer, raw inputs, a second ACSF seed: results/transfer_s1.md
      - Transfer, GPI without psi_H: results/transfer_entropy0.md
      - Transfer, psi_H trained on its own, GPI without it: results/transfer_hown_entropy0.md
      - Transfer at 10k frames: results/transfer_10k.md
      - Transfer, the paper's critic: results/transfer_paper_critic.md
      - Transfer without the task metric: results/transfer_qloss.md
      - Transfer with goal relabelling: results/transfer_relabel.md
      - Transfer, constant feature in closed form: results/transfer_dropc.md
      - Transfer, the same, GPI without psi_H: results/transfer_dropc_entropy0.md
      - Transfer on Meta-World: results/transfer_metaworld.md
      - Meta-World, replay kept: results/transfer_metaworld_keep_replay.md
      - "HalfCheetah: one agent over w": results/halfcheetah.md
      - Robustness: results/robustness.md
      - Throughput: results/throughput.md
      - "Evaluation: batched vs one by one": results/evaluation_speed.md
      - "Profile of one iteration": results/profile.md
  - Layout: layout.md
  - API reference:
      - api/index.md
      - Loss and schedule: api/objectives.md
      - Modules: api/modules.md
      - Environments and transforms: api/envs.md
      - Transfer: api/transfer.md
      - Task inference (eq. 9): api/task_inference.md
      - Evaluation: api/evaluation.md
      - Data: api/data.md
      - Checkpoints: api/checkpoint.md
      - Keys: api/keys.md
      - Training (the recipes' side): api/training.md
