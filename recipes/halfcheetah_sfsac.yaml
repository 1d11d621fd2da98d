# HalfCheetah-v5, phi = (reward_forward, reward_ctrl): SF-SAC with w drawn per episode, or a SAC
# specialist on one w. Every field can be overridden on the command line, e.g.
#   python recipes/halfcheetah_sfsac.py collector.total_frames=100000 seed=1
#   python recipes/halfcheetah_sfsac.py agent=sac task=[-1.0,1.0]
# The default budget (10k frames) is a CPU smoke run, far from a trained cheetah; the benchmark
# (benchmarks/halfcheetah.py) runs 100k frames and writes docs/results/halfcheetah.md.
agent: sfsac                # sfsac (psi(s, a, w), actor(s, w), w drawn per episode) | sac (SACLoss on one w)
train_weights:              # sfsac: the set w is drawn from at every reset (w = (w_forward, w_ctrl))
  - [1.0, 1.0]              # forwards: HalfCheetah's own reward
  - [-1.0, 1.0]             # backwards
  - [0.5, 1.0]
  - [-0.5, 1.0]
task: [1.0, 1.0]            # sac: the one w it is trained on (its reward is phi . task)
eval_weights:               # evaluated after training and every eval.every_frames (sfsac: zero-shot)
  - [1.0, 1.0]
  - [-1.0, 1.0]
  - [0.75, 1.0]             # held out: not in train_weights
  - [-0.75, 1.0]            # held out
seed: 0                     # seeds torch, the env, the w draws and the evaluation episodes
device: cpu                 # cpu | cuda | auto (cuda when available)
threads: 1                  # torch CPU threads
run_dir: runs/halfcheetah_${agent}_s${seed}  # eval.csv, logs and checkpoint go here (an existing run is refused)
resume: false               # continue run_dir's checkpoint: records cut back to it, RNG states restored; a
                            # changed setting that alters the run (seed, env, optim, ...) is refused by name
stop_after_frames: null     # stop as if interrupted after this many frames (time-boxed jobs, tests)

env:
  name: HalfCheetah-v5      # a gymnasium MuJoCo env whose info dict holds the reward terms
  terms: [reward_forward, reward_ctrl]  # info-dict entries stacked into phi, in w's order
  max_episode_steps: 1000   # gymnasium's time limit (truncation, never termination)

collector:
  total_frames: 10000       # env steps in the whole run
  frames_per_batch: 1000    # env steps per collector batch (TorchRL's SAC recipe: 1000)
  init_random_frames: 5000  # uniform random actions before the policy acts

replay_buffer:
  size: 1000000             # transitions kept (LazyTensorStorage)
  relabel: 0.5              # sfsac: fraction of each batch given another w of train_weights (GoalRelabel;
                            # exact for successor features: phi does not depend on w)

optim:
  batch_size: 256           # transitions per gradient update
  lr: 3.0e-4                # Adam learning rate (actor, critic, alpha)
  gamma: 0.99               # discount
  tau: 0.005                # SoftUpdate rate of the critic target
  utd_ratio: 1.0            # gradient updates per collected frame (TorchRL's SAC recipe: 1)
  fused: true               # torch's fused Adam (one kernel for all parameters, on CPU too; the same update up
                            # to float rounding); false: the loop over parameters

network:
  num_cells: [256, 256]     # hidden sizes of actor and critic
  layer_norm: true          # LayerNorm in the critic's hidden layers (both agents)

loss:                       # SFSACLoss options (sac ignores them); see its docstring
  psi_loss: task_metric     # task_metric | q | per_feature
  twin_rule: q              # q | feature_mean | elementwise
  alpha_init: 1.0           # initial SAC temperature (tuned after that; TorchRL's SAC recipe: 1.0)

gpi:
  num_samples: 0            # sampled actions per library policy at each step besides its mean (more candidates
                            # let the max over Q pick its errors: halfcheetah.md's GPI scoring section)
  entropy_weight: 1.0       # weight of psi_H in the Q that scores the candidates: 1, the soft Q psi was trained
                            # on (psi_H is learned only beside psi_ctrl, whose w_ctrl = 1 is shared); 0: psi[:D] . w

eval:
  every_frames: 10000       # evaluate after every this many frames (and at the end)
  episodes: 1               # episodes per w
  max_steps: 1000           # steps per evaluation episode
  seed: 1000                # seed of the first evaluation episode

checkpoint:
  every_frames: 20000       # write run_dir/checkpoint every this many frames (and at the end); a multiple of
                            # env.max_episode_steps (and of frames_per_batch) falls between episodes, where a
                            # resume replays the uninterrupted run exactly

logger:
  backend: csv              # csv | wandb | tensorboard | "" (none)
  exp_name: halfcheetah     # run name in the logger
  project: acsf_torchrl     # wandb project
  entity: null              # wandb entity
  group: null               # wandb group
  mode: offline             # wandb mode; the WANDB_MODE environment variable wins

hydra:
  run:
    dir: ${run_dir}
  output_subdir: .hydra
  job:
    chdir: false
