"""Pytest set-up shared by tests/ and the doctests of acsf_torchrl/."""

import os

os.environ.setdefault("MUJOCO_GL", "disable")  # no display on CI
os.environ.setdefault("WANDB_MODE", "offline")  # never touch the network

import torch

# Small nets on a shared 2-core machine: one thread avoids oversubscription stalls.
torch.set_num_threads(1)

# Tests that start recipe runs take 10-100 s each, most others well under a second. Collected
# first, the slow ones are shared out between the xdist workers while both are busy, and the
# run ends on quick tests instead of one worker finishing a long test alone.
_SLOW = ("tests/recipes/", "tests/benchmarks/test_robustness.py")


def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda item: not item.nodeid.startswith(_SLOW))  # stable: order kept within
