"""Roll out the scripted expert and a random policy on the multi-goal reacher.

A one-minute check that the install works: prints, per goal split, the mean return
and the episode success rate of both policies, and checks that the hand-crafted
features of eq. 8 reproduce the reward (phi . w == r).

    python recipes/rollout_demo.py
"""

from __future__ import annotations

import torch
from torchrl.envs import TransformedEnv

from acsf_torchrl.envs import (
    FeatureTransform,
    ReacherExpert,
    make_multigoal_reacher,
    reacher_episode_success,
)
from acsf_torchrl.modules import ReacherL2Features, ReacherL2TaskWeights


def main(episodes: int = 8, steps: int = 100) -> None:
    torch.manual_seed(0)
    for split in ("train", "test"):
        env = TransformedEnv(
            make_multigoal_reacher(split, seed=0, max_episode_steps=steps),
            FeatureTransform(ReacherL2Features()),
        )
        for name, policy in (("expert", ReacherExpert()), ("random", None)):
            returns, wins, err = [], [], 0.0
            for _ in range(episodes):
                td = env.rollout(steps, policy)
                returns.append(td["next", "reward"].sum().item())
                wins.append(bool(reacher_episode_success(td["next", "success"])))
                reward = (td["next", "features"] * ReacherL2TaskWeights()(td)["task_weights"]).sum(
                    -1
                )
                err = max(err, (reward - td["next", "reward"].squeeze(-1)).abs().max().item())
            print(
                f"{split:5s} {name:6s} return {sum(returns) / episodes:8.3f}  "
                f"success {sum(wins)}/{episodes}  max |phi.w - r| {err:.1e}"
            )


if __name__ == "__main__":
    main()
