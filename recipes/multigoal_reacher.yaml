# Multi-goal reacher (paper section 4, Figures 2 and 6): ACSF vs goal-conditioned SAC.
# Every field can be overridden on the command line, e.g.
#   python recipes/multigoal_reacher.py agent=both collector.total_frames=50000
# The default finishes in a few minutes on a 2-core CPU.
defaults:
  - _self_
  - loss: null              # loss=paper: the paper's critic (eq. 12, feature-mean twin, no layer norm)
  - preset: null            # preset=paper: Table 1's sizes (hidden 1024, batch 256, lr 1e-4)

agent: acsf                 # acsf (SF-SAC on phi) | sac (SACLoss on the true reward) | both (one after the other)
features: handcrafted       # handcrafted (eq. 8) | learned (phi, w from features_checkpoint) | phi_fixed_w_regressed | w_fixed_phi_regressed (Figure 2)
features_checkpoint: null   # phi / w checkpoint written by recipes/pretrain_features.py (features=learned); null: pretrain them first, in this run
pretrain: {}                # overrides of pretrain_features.yaml for that in-run pretraining, e.g. +pretrain.optim.steps=2000
feature_dim: 8              # D of the learned features; must match features_checkpoint (hand-crafted: 4, eq. 8)
features_residual: false    # features=learned: append r - phi . w(g) as a feature with weight 1, so phi . w = r exactly where the agent goes (ResidualFeatures; with replay_buffer.relabel_goals=0: the residual is the stored goal's)
features_online: false      # features=learned: keep regressing phi on the replay's rewards during RL (w fixed), so phi . w fits where the agent goes (docs/results/reward_fit.md)
feature_scaling:            # ACSF only (FeatureStandardizer): phi' = (phi - mean) / std, w' = std * w,
  method: none              # none (the raw features: eq. 8's constant learned, from its exact psi with
                            # network.psi_baseline) | drop_constant (constant features dropped, their psi
                            # in closed form, the rest raw; raw where phi or w is trained) | standardize
                            # (that, the rest standardised)
  frames: 2000              # uniformly random transitions the statistics are calibrated on
  weight_l1: auto           # a number: then every kept feature times one factor, w divided by it, so that the
                            # train goals' mean ||w'(g)||_1 is this (how fast Q's reward part learns under Adam:
                            # FeatureStandardizer.rescaled); with method=none the constant feature too.
                            # auto: 0.2 with method=none on fixed phi and w (weight_l1_for), else none,
                            # and on a resume what the run had (older runs: none); null: none
seed: 0                     # seeds torch, numpy, the envs and the evaluation poses
device: cpu                 # cpu | cuda | auto (cuda when available): networks, updates, the memory replay;
                            # the training envs step on CPU, the collector moves their data (no GPU here: untested)
threads: 1                  # torch CPU threads; more than 1 is slower for these small nets on a busy 2-core machine
run_dir: runs/reacher_${agent}_${features}_s${seed}  # eval CSV, plot, checkpoints, logs go here
resume: false               # continue from run_dir's last good checkpoint (it must exist; a damaged newest one is
                            # skipped for checkpoint.old); eval.csv and CSV logs are cut back to its frames, and a
                            # changed setting that alters the run (seed, lr, sizes: see RUN_SETTINGS) is refused
resume_allow: []            # settings a resume may change all the same, e.g. [optim.lr]; each change is
                            # recorded in the checkpoint (setting_changes, with the frame count)
stop_after_frames: null     # stop as if interrupted after this many frames (time-boxed jobs, tests)

env:
  max_episode_steps: 100    # env steps per episode (time limit: truncated, never terminated)
  frame_skip: 2             # physics steps of 0.02 s per env step
  num_envs: null            # training envs stepped as one batch (null: one unbatched env);
                            # N envs cost TorchRL's per-step overhead once per N frames

collector:
  total_frames: 30000       # env steps in the whole run
  frames_per_batch: 200     # env steps per collector batch
  init_random_frames: 2000  # uniform random actions before the policy acts
  num_workers: 1            # 1: the env steps in this process (TorchRL Collector) | N > 1: N envs in N processes
                            # (MultiSyncCollector; each env seeded from seed, frames_per_batch split evenly);
                            # such a run cannot be resumed (the workers' RNG states are not checkpointed)
  backend: local            # local (this machine's processes) | ray (num_workers Ray actors: RayCollector, the
                            # `ray` extra; the cluster RAY_ADDRESS names, else a local Ray; see docs/recipes/cluster.md)

replay_buffer:
  size: 100000              # transitions kept
  storage: memory           # memory (LazyTensorStorage on device) | memmap (LazyMemmapStorage: files in
                            # run_dir/<agent>/replay_memmap, for buffers larger than RAM; started afresh by
                            # every process of the run, a resume refills them from the checkpoint)
  relabel_goals: 0.5        # fraction of each batch given another goal (acsf_torchrl.training.relabel);
                            # 0: none, as the paper (loss=paper sets it)
  relabel_from: future      # where those goals come from. ACSF only (GoalRelabel; exact for successor
                            # features, whose phi does not read the goal): train_goals | goal_space (4096
                            # goals drawn over the env's whole goal space, seeded by the run's seed, the
                            # held-out ones' region included). Both agents (HER, TorchRL's HERReplayBuffer,
                            # the reward recomputed for the new goal): future | episode | final | random, a
                            # position the finger reached later in the episode, in it, at its end, anywhere
  batches_per_call: 64      # updates whose batches one buffer.sample() draws (then split): one gather
                            # over the stored entries instead of one per update, the same distribution,
                            # the draws in another order than 1 (a sample() per update, as before)

optim:
  batch_size: 256           # transitions per gradient update
  lr: 3.0e-4                # Adam learning rate (all networks)
  gamma: 0.99               # discount
  tau: 0.005                # SoftUpdate rate of the critic target
  utd_ratio: 0.5            # gradient updates per collected frame
  actor_every: 1            # actor and alpha step every this many critic updates (Table 1: 1)
  target_every: 1           # critic target moves every this many critic updates (Table 1: 4)
  max_grad_norm: null       # clip the gradient norm of every update to this (null: no clipping)
  fused: true               # torch's fused Adam (one kernel for all parameters, on CPU too; the same update up
                            # to float rounding); false: the loop over parameters, as runs recorded before it

network:
  num_cells: [256, 256]     # hidden sizes of actor and critic (psi or Q), the same for both agents
  activation: relu          # relu | tanh | elu, between layers of actor and critic (TorchRL's SAC recipe: relu)
  critic_activation: null   # null: activation; tanh gives SAC's Q the Tanh of TorchRL MLP's default
                            # (what the benchmark's sac_tanh_critic runs used)
  layer_norm: false         # LayerNorm after every hidden layer of the critic (psi or SAC's Q; both agents);
                            # off: with HER and psi's goal baseline both learned faster without (learning.md)
  goal_offset: false        # actor and critic also read goal - finger xy (InputMLP; both agents)
  standardize_inputs: true  # actor and critic standardise their inputs entry by entry (InputMLP; both
                            # agents), with fixed statistics of input_frames random transitions
  input_frames: 2000        # of a fresh training env seeded by seed; saved in the checkpoint
  psi_baseline: auto        # ACSF only: auto (goal for handcrafted features, else none) | none | goal | state:
                            # psi = phi'(x) / (1 - gamma) + its MLP, psi starting at the successor features of
                            # staying at x: the finger at the goal, or the current state (SuccessorBaseline)
  psi_head: plain           # ACSF only, hand-crafted features: plain (psi's MLP outputs its components) | q_aligned
                            # (its outputs read in the goal's Q frame, Q = ||w|| times one output: QAlignedHead;
                            # it learned less: docs/concepts.md, which output carries Q) | goal_centred (read
                            # as eq. 8's psi of the finger's offset from the goal, Q = -one output: GoalCentredHead)

loss:                       # see SFSACLoss; loss=paper restores the paper's critic
  psi_loss: q               # q (Q error on the own task: with HER the batch's goals are already spread) |
                            # task_metric (and on E_g[w w^T]: without HER) | per_feature (paper eq. 12)
  twin_rule: q              # q (lower psi . w) | feature_mean (paper) | elementwise
  entropy_in: separate      # separate (psi_H with weight 1) | features (paper eq. 5)
  entropy_loss: in_q        # separate psi_H: in_q (its error counted in Q's) | own (regressed on its own)
  alpha_init: 0.05          # initial SAC temperature (tuned automatically after that)
  deactivate_vmap: false    # both agents: false runs the twin critics as one batched matmul per layer (the
                            # numbers of vmap, without its per-call cost); true in a Python loop (TorchRL's
                            # argument; the same learning up to float rounding, speed: throughput.md)

compile:                    # as TorchRL's SAC recipe: torch.compile the loss (forward and backward)
  compile: false            # meant for GPUs, where kernel launches dominate (unmeasured: no GPU here); on
                            # a 2-core CPU a few % slower (docs/results/throughput.md), a minute of warm-up
  compile_mode: null        # torch.compile mode: null (default) | reduce-overhead | max-autotune
  backend: inductor         # torch.compile backend (eager: dynamo only, for debugging)

eval:
  every_frames: 5000        # evaluate after every this many frames (and at the end)
  seed: 1000                # seed of the first evaluation pose: pose j of goal i (of N) is seed + j N + i
  episodes_per_goal: 1      # start poses per goal and evaluation (1: one episode per goal; more: the same
                            # first pose and more after it, a finer curve; training is unchanged)
  batched: true             # a split's episodes stepped together in one batched env, each from the start
                            # it has one by one (the actor's actions equal up to float rounding); false:
                            # one episode after another, as every benchmark row ran (the reacher only)

checkpoint:
  every_frames: 10000       # write run_dir/<agent>/checkpoint every this many frames (and at the end); at a
                            # multiple of the episode length (and of frames_per_batch) a resume replays the
                            # uninterrupted run exactly, elsewhere it restarts the episode in progress

logger:
  backend: csv              # csv | wandb | tensorboard | "" (none); wandb without wandb installed falls back on csv
  exp_name: multigoal_reacher  # run name in the logger
  project: acsf_torchrl     # wandb project
  entity: null              # wandb entity
  group: null               # wandb group
  mode: offline             # wandb mode; the WANDB_MODE environment variable wins

hydra:
  run:
    dir: ${run_dir}
  output_subdir: null      # the recipe writes run_dir/.hydra/config.yaml once the run starts for real
  job:
    chdir: false
