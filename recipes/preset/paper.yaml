# @package _global_
# Table 1 of the paper: ACSF hyperparameters.
network:
  num_cells: [1024, 1024]   # psi and policy hidden layers
optim:
  batch_size: 256           # samples per minibatch
  lr: 1.0e-4                # Adam learning rate
  gamma: 0.99               # discount
  actor_every: 1            # actor update rate
  target_every: 4           # psi update rate
