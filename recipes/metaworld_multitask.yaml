# Meta-World reach-v3 + door-close-v3 trained jointly (paper section 4, Figure 7): ACSF vs
# goal-conditioned SAC, success rate per task. The training fields (collector, optim,
# network, loss, eval, checkpoint, logger) come from multigoal_reacher.yaml, documented there;
# this file sets what differs. E.g.
#   python recipes/metaworld_multitask.py agent=both env.tasks=[reach-v3]
defaults:
  - multigoal_reacher
  - _self_

features: reward            # reward (D=1: phi = r, w = 1, a sanity baseline equal to SAC in expectation) | learned (phi, w from features_checkpoint)
run_dir: runs/metaworld_${agent}_${features}_s${seed}

env:
  tasks: [reach-v3, door-close-v3]  # trained jointly, the task one-hot is part of the goal; one task alone: [reach-v3]
  max_episode_steps: 150    # env steps per episode (the scripted experts succeed within ~75)

collector:
  total_frames: 30000
  frames_per_batch: 300
  init_random_frames: 3000

eval:
  every_frames: 10000
  episodes_per_task: 5      # seeded episodes (goal positions) per task per evaluation

logger:
  exp_name: metaworld_multitask

network:
  layer_norm: true          # the critic its measured runs used (the reacher dropped it later, with HER)

# inputs standardised as on the reacher (inherited: with them ACSF learned reach better and SAC
# door-close, docs/results/learning.md); the features kept as they are: the learned ones and
# phi = r have no constant to drop
feature_scaling:
  method: none
  weight_l1: null           # phi = r, w = 1 as measured (the reacher's rescaling is unmeasured here)
# no goal relabelling: HER recomputes a reached goal's reward, and Meta-World's tasks give no
# goal_reward; psi trained in the task metric, the loss its measured ACSF used
replay_buffer:
  relabel_goals: 0.0
  relabel_from: train_goals # the setting its benchmark runs recorded: their checkpoints resume
loss:
  psi_loss: task_metric
