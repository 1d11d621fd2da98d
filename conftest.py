"""Pytest set-up shared by tests/ and the doctests of acsf_torchrl/."""

import os

os.environ.setdefault("MUJOCO_GL", "disable")  # no display on CI
os.environ.setdefault("WANDB_MODE", "offline")  # never touch the network

import torch

# Small nets on a shared 2-core machine: one thread avoids oversubscription stalls.
torch.set_num_threads(1)
