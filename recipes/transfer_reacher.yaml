# Zero-shot transfer on the multi-goal reacher: infer w (eq. 9) from N rewarded transitions of a
# new task, act with GPI over the trained ACSF agent's policies. Needs agents trained by
# recipes/multigoal_reacher.py agent=both (hand-crafted features) in run_dir, e.g.
#   python recipes/transfer_reacher.py run_dir=runs/reacher_both_handcrafted_s0
seed: 0                       # seeds the exploration data, the cover goals and GPI's action samples
threads: 1                    # torch CPU threads (why 1: docs/results/throughput.md, Threads)
device: cpu                   # cpu | cuda | auto
run_dir: runs/reacher_both_handcrafted_s0  # holds acsf/checkpoint (and sac/checkpoint, optional)
sac_run_dir: ${run_dir}       # where sac/checkpoint is, if not beside ACSF's (e.g. another benchmark run)
results: docs/results/transfer.md  # the markdown table this script writes
raw_csv: ${run_dir}/transfer.csv   # every measured row, for plots

env:
  max_episode_steps: 100      # env steps per episode (as in training)
  frame_skip: 2               # physics steps of 0.02 s per env step (as in training)

inference:
  num_transitions: [10, 100, 1000]  # N: rewarded transitions of the new task, uniformly random actions
  p: 2.0                      # eq. 9's exponent (2: least squares, 1: robust IRLS)
  l2: 0.0                     # ridge on w
  goal_grid_step: 0.0025      # spacing of the goal grid that infer_goal chooses from
  reward_noise: 0.0           # std of Gaussian noise on the observed rewards (0: the env's exact reward)

gpi:
  num_samples: 0              # sampled candidate actions per kept library policy (besides its mean)
  top_k: 1                    # per state, score only the k policies whose own mean action is worth most (1 with no samples: act with the best policy's mean)
  alternative: {num_samples: 4, top_k: 4}  # a second GPI over the train goals for comparison (null: none)
  uniform: {num_samples: 4, top_k: 4, num_uniform: 64}  # a third: the second + actions drawn uniformly in the action box, scored under every kept Q_i (null: none)
  entropy_weight: 1.0         # weight of psi_H in Q: 1, the soft Q psi was trained on; 0 reads psi[:D] alone, whose
                              # ||mu||^2 part drifts with psi_H under loss.entropy_loss=in_q (see SFSACLoss)
  cover_goals: 32             # extra library goals drawn uniformly in the reachable annulus (0: train goals only)

eval:
  episodes_per_goal: 2        # evaluation episodes per held-out goal (seeded start poses)
  seed: 2000                  # seed of the first evaluation episode

nongoal:
  num_transitions: 100        # N for the non-goal rewards
  mix_goals: [0, 4]           # indices into the train goals: r = a r_g1 + (1 - a) r_g2
  mix_weight: 0.6             # a
  direction_deg: 200.0        # r = u . finger, u at this angle: reach as far as possible along u
  episodes: 6                 # evaluation episodes per non-goal task

hydra:
  run:
    dir: ${run_dir}/transfer_hydra
  output_subdir: null
  job:
    chdir: false
