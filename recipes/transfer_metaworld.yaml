# Few-shot transfer to Meta-World reach-wall-v3 (paper appendix A.3): fine-tune an agent trained on
# reach + door-close (recipes/metaworld_multitask.py agent=both) vs training from scratch, for ACSF
# and SAC. The training fields come from metaworld_multitask.yaml (and multigoal_reacher.yaml). E.g.
#   python recipes/transfer_metaworld.py pretrained_dir=runs/metaworld_both_reward_s0 finetune.frames=30000
defaults:
  - metaworld_multitask
  - _self_

agent: both                 # unused here: `arms` says what runs
pretrained_dir: runs/metaworld_both_${features}_s${seed}  # holds acsf/checkpoint and sac/checkpoint from metaworld_multitask.py
pretrained:                 # each agent's pretrained folder (holding checkpoint/); default: agent=both's layout
  acsf: ${pretrained_dir}/acsf  # ACSF's, for the acsf_finetune arm
  sac: ${pretrained_dir}/sac    # SAC's, for the sac_finetune arm
per_agent:                  # merged into that agent's arms: its pretraining's settings where they differ
  acsf: {}                  # e.g. +per_agent.acsf.features_online=true
  sac: {}                   # e.g. +per_agent.sac.features=reward +per_agent.sac.feature_dim=8
run_dir: runs/transfer_metaworld_${features}_s${seed}     # one folder per arm: eval.csv, checkpoints
results: docs/results/transfer_metaworld.md               # table and curve this script writes
arms: [acsf_finetune, acsf_scratch, sac_finetune, sac_scratch]  # <agent>_<finetune|scratch>

new_task: reach-wall-v3     # the task transferred to
new_task_slot: 0            # it takes this pretraining task's one-hot slot (0: reach-v3, the closest skill)

finetune:
  frames: 30000             # env steps on the new task, for every arm
  keep_replay: false        # fine-tuning keeps the pretraining replay buffer (old tasks' data) or starts empty
