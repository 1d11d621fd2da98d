# Learning phi and w from rewards (paper 3.2.2-3.2.3, Figure 5, A.1). Every field can be
# overridden on the command line, e.g.
#   python recipes/pretrain_features.py method=stagewise optim.steps=2000
# The default: the joint decomposition (eq. 11) on the multi-goal reacher.
seed: 0                      # seeds data collection, the split and training
device: cpu                  # cpu | cuda | auto (cuda when available)
method: joint                # joint (eq. 11) | stagewise (Barreto et al. 2020) | mlp_goal | mlp_no_goal (Figure 5) | fixed_phi | fixed_w (Figure 2, reacher only)
checkpoint: runs/pretrain_features/${method}_s${seed}.pt  # phi / w checkpoint for the RL recipes; null: don't save
log_every: 1000              # print training loss and held-out R^2 every this many steps (0: never)
threads: null                # torch CPU threads (null: torch's default; 1 avoids oversubscription when runs share cores)

env:
  name: reacher              # reacher (multi-goal dm_control reacher) | metaworld (tasks below)
  max_episode_steps: 100     # env steps per collected episode
  frame_skip: 2              # reacher: physics steps of 0.02 s per env step
  metaworld_tasks: [reach-v3, door-close-v3]  # metaworld: tasks trained jointly (task one-hot in the goal)
  metaworld_train_seeds: [0, 1, 2, 3]  # metaworld: each seed fixes one goal per task (the seen goals)
  metaworld_test_seeds: [100, 101]     # metaworld: seeds of the unseen goals

data:
  path: null                 # folder with train/ and test/ datasets: loaded if there, else collected and saved there; null: collect, don't save
  episodes_per_task: 50      # collected episodes per training goal / task (fewer fit the reward worse where the RL agent goes: docs/results/reward_fit.md)
  test_episodes_per_task: 6  # collected episodes per unseen goal / task
  expert_share: 0.8          # share of expert episodes (paper: 0.75-0.85)
  action_noise: 0.1          # std of Gaussian noise on the random policy's actions
  expert_noise: 0.0          # std of Gaussian noise on the expert's actions
  holdout_fraction: 0.2      # share of each training goal's episodes held out to measure R^2 on seen goals
  progress: true             # tqdm progress bar while collecting

model:
  feature_dim: 4             # D, the number of features (fixed_phi / fixed_w: must be 4, eq. 8)
  phi_cells: [256, 256]      # hidden sizes of phi(s, a, s') (also the stage-wise trunk)
  w_cells: [64, 64]          # hidden sizes of w(g) (Table 1: 64)
  w_weight_norm: true        # weight normalisation on w's layers (appendix A.1)
  mlp_cells: [256, 256]      # hidden sizes of the joint-head MLP baselines

loss:
  p: 2.0                     # exponent of eq. 11 (p >= 1)
  feature_reg: 0.0           # coefficient of mean ||phi||^2
  weight_reg: 0.0            # coefficient of mean ||w||^2

optim:
  steps: 10000               # gradient steps (stage 1 for stagewise)
  batch_size: 256            # transitions per step (Table 1: 256)
  lr: 1.0e-3                 # Adam learning rate
  stage2_l2: 0.0             # stagewise: ridge coefficient when refitting the heads by eq. 9

eval:
  fit_fraction: 0.5          # share of each unseen goal's episodes used to fit w by eq. 9 (few-shot); the rest evaluates
  refit_l2: 1.0e-6           # ridge coefficient of that eq. 9 fit
