from __future__ import annotations

import pytest
import torch

import acsf_torchrl.objectives
import acsf_torchrl.objectives.decomposition
import acsf_torchrl.transfer
import acsf_torchrl.transfer.task_inference
from acsf_torchrl.modules import ReacherL2TaskWeights
from acsf_torchrl.task_inference import (
    fit_task_weights,
    infer_goal,
    infer_task_weights,
    reward_metrics,
    solve_task_weights,
)
from benchmarks.robustness_actions import near_duplicate_features

D = 4


def synthetic(n: int, *, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    phi = torch.randn(n, D, generator=g, dtype=torch.float64)
    w = torch.randn(D, generator=g, dtype=torch.float64)
    return phi, w, phi @ w


class TestInferTaskWeights:
    def test_recovers_true_w(self):
        phi, w, r = synthetic(30)
        for p in (2.0, 1.5, 1.0):
            w_hat, r2 = infer_task_weights(phi, r, p=p)
            torch.testing.assert_close(w_hat, w, atol=1e-6, rtol=0)
            assert r2 == pytest.approx(1.0)

    def test_recovers_reacher_eq8_weights(self):
        # eq. 8: phi = (1, mu, ||mu||^2), w(g) = (-||g||^2, 2g, -1)
        g = torch.Generator().manual_seed(1)
        mu, goal = 0.2 * torch.rand(40, 2, generator=g), torch.tensor([0.1, -0.05])
        phi = torch.cat([torch.ones(40, 1), mu, (mu**2).sum(-1, keepdim=True)], -1)
        w_hat, _ = infer_task_weights(phi, -((mu - goal) ** 2).sum(-1, keepdim=True))
        expected = torch.tensor([-(goal**2).sum(), 2 * goal[0], 2 * goal[1], -1.0])
        torch.testing.assert_close(w_hat, expected, atol=1e-4, rtol=0)
        assert w_hat.dtype == torch.float32

    def test_p2_equals_lstsq(self):
        phi, _, r = synthetic(50)
        noisy = r + 0.3 * torch.randn(50, generator=torch.Generator().manual_seed(2), dtype=r.dtype)
        w_hat, r2 = infer_task_weights(phi, noisy)
        reference = torch.linalg.lstsq(phi, noisy[:, None]).solution[:, 0]
        torch.testing.assert_close(w_hat, reference)
        residual = noisy - phi @ reference
        expected_r2 = 1 - residual.pow(2).sum() / (noisy - noisy.mean()).pow(2).sum()
        assert r2 == pytest.approx(float(expected_r2))
        assert r2 < 1.0

    def test_ridge_matches_the_decomposition_solver(self):
        phi, _, r = synthetic(20)
        w_hat, _ = infer_task_weights(phi, r, l2=0.5)
        torch.testing.assert_close(w_hat, solve_task_weights(phi, r, l2=0.5))
        assert w_hat.norm() < infer_task_weights(phi, r)[0].norm()

    def test_p1_is_robust_to_corrupted_rewards_p2_is_not(self):
        phi, w, r = synthetic(200, seed=3)
        corrupted = r.clone()
        bad = torch.randperm(200, generator=torch.Generator().manual_seed(4))[:30]  # 15%
        corrupted[bad] += (
            20.0 * torch.randn(30, generator=torch.Generator().manual_seed(5)).double()
        )
        w1, r2_1 = infer_task_weights(phi, corrupted, p=1)
        w2, _ = infer_task_weights(phi, corrupted, p=2)
        assert (w1 - w).norm() < 1e-4
        assert (w2 - w).norm() > 0.5
        assert r2_1 < 1.0  # R^2 is that of the fit on the corrupted data

    def test_p1_minimises_the_absolute_error(self):
        phi, _, r = synthetic(40, seed=6)
        noisy = r + torch.randn(40, generator=torch.Generator().manual_seed(7), dtype=r.dtype)
        w1, _ = infer_task_weights(phi, noisy, p=1)
        best = (phi @ w1 - noisy).abs().sum()
        g = torch.Generator().manual_seed(8)
        for _ in range(20):  # no nearby w does better
            nearby = w1 + 1e-2 * torch.randn(D, generator=g, dtype=w1.dtype)
            assert (phi @ nearby - noisy).abs().sum() >= best - 1e-9

    def test_constant_rewards_give_nan_r2(self):
        phi, _, _ = synthetic(10)
        phi[:, 0] = 1.0
        w_hat, r2 = infer_task_weights(phi, torch.full((10,), 2.0, dtype=phi.dtype))
        torch.testing.assert_close(w_hat, torch.tensor([2.0, 0, 0, 0], dtype=phi.dtype))
        assert r2 != r2  # NaN: R^2 is undefined without variance

    @pytest.mark.parametrize(
        ("features", "rewards", "kwargs", "match"),
        [
            (torch.zeros(0, D), torch.zeros(0), {}, "empty batch"),
            (torch.randn(3, D), torch.zeros(3), {}, "rank deficient"),
            (torch.randn(10, 2).repeat(1, 2), torch.zeros(10), {}, "rank deficient"),
            (torch.randn(10, D), torch.zeros(9), {}, "rewards must be"),
            (torch.randn(10, D), torch.zeros(10, 2), {}, "rewards must be"),
            (torch.randn(10), torch.zeros(10), {}, r"features must be \[N, D\]"),
            (torch.randn(10, D), torch.tensor([float("nan")] * 10), {}, "NaN"),
            (torch.full((10, D), float("inf")), torch.zeros(10), {}, "NaN or inf"),
            (torch.randn(10, D), torch.zeros(10), {"p": 3.0}, "p must lie"),
            (torch.randn(10, D), torch.zeros(10), {"l2": -1.0}, "l2 must be"),
        ],
    )
    def test_errors(self, features, rewards, kwargs, match):
        with pytest.raises(ValueError, match=match):
            infer_task_weights(features, rewards, **kwargs)

    def test_ridge_solves_a_rank_deficient_batch(self):
        phi = torch.randn(3, D, dtype=torch.float64)
        w_hat, _ = infer_task_weights(phi, torch.ones(3, dtype=torch.float64), l2=1e-3)
        assert torch.isfinite(w_hat).all() and w_hat.shape == (D,)


class TestInferGoal:
    @staticmethod
    def reacher_data(goal: torch.Tensor, n: int = 60) -> tuple[torch.Tensor, torch.Tensor]:
        g = torch.Generator().manual_seed(3)
        mu = 0.4 * torch.rand(n, 2, generator=g) - 0.2
        phi = torch.cat([torch.ones(n, 1), mu, (mu * mu).sum(-1, keepdim=True)], -1)
        return phi, -((mu - goal) ** 2).sum(-1)

    def test_picks_the_candidate_whose_weights_explain_the_rewards(self):
        goal = torch.tensor([0.12, -0.07])
        candidates = torch.tensor([[0.1, -0.07], [0.12, -0.07], [-0.12, 0.07], [0.0, 0.0]])
        phi, r = self.reacher_data(goal)
        found, r2 = infer_goal(phi, r, ReacherL2TaskWeights().module, candidates)
        torch.testing.assert_close(found, goal)
        assert r2 == pytest.approx(1.0)
        # without the true goal among them: the nearest candidate, with a worse fit
        found, r2_off = infer_goal(phi, r, ReacherL2TaskWeights().module, candidates[[0, 2, 3]])
        torch.testing.assert_close(found, candidates[0])
        assert r2_off < 1.0 - 1e-3

    def test_refuses_bad_candidates_and_weights(self):
        phi, r = self.reacher_data(torch.tensor([0.1, 0.0]))
        with pytest.raises(ValueError, match=r"candidates must be a non-empty \[K, G\]"):
            infer_goal(phi, r, ReacherL2TaskWeights().module, torch.zeros(0, 2))
        with pytest.raises(ValueError, match=r"expected \[K, D\] = \[2, 4\]"):
            infer_goal(phi, r, lambda g: torch.zeros(g.shape[0], 3), torch.zeros(2, 2))


class TestInferTaskWeightsIllPosed:
    def test_below_the_float32_resolution_is_rank_deficient(self):
        # the third column differs from the first by float32 rounding noise only: w ~ 1e1..1e6
        phi, rewards = near_duplicate_features(1e-6)
        with pytest.raises(ValueError, match=r"rank deficient.*rank 2 < D = 3"):
            infer_task_weights(phi, rewards)
        w_hat, _ = infer_task_weights(phi, rewards, l2=1e-3)  # ridge still answers
        assert w_hat.abs().max() < 2

    def test_ill_conditioned_warns(self):
        phi, rewards = near_duplicate_features(1e-4)
        with pytest.warns(UserWarning, match="nearly rank deficient.*condition number"):
            infer_task_weights(phi, rewards)

    def test_well_conditioned_is_silent(self, recwarn):
        phi, _, rewards = synthetic(50)
        infer_task_weights(phi.float(), rewards.float())
        assert not [m for m in recwarn if issubclass(m.category, UserWarning)]

    def test_int_features_give_float_weights(self):
        g = torch.Generator().manual_seed(0)
        phi = torch.randint(0, 5, (40, 2), generator=g)
        w_true = torch.tensor([0.5, -1.5])
        w_hat, r2 = infer_task_weights(phi, phi.float() @ w_true)
        assert w_hat.dtype == torch.get_default_dtype()
        torch.testing.assert_close(w_hat, w_true)
        assert r2 == pytest.approx(1.0)


class TestLeastSquares:
    def test_matches_torch_lstsq(self):
        phi = torch.randn(64, 5, dtype=torch.float64)
        reward = torch.randn(64, 1, dtype=torch.float64)
        expected = torch.linalg.lstsq(phi, reward).solution.squeeze(-1)
        torch.testing.assert_close(solve_task_weights(phi, reward), expected)

    def test_ridge_is_the_closed_form(self):
        phi, reward = torch.randn(30, 4, dtype=torch.float64), torch.randn(30, dtype=torch.float64)
        expected = torch.linalg.solve(phi.T @ phi + 0.5 * torch.eye(4, dtype=phi.dtype), phi.T @ reward)  # fmt: skip
        torch.testing.assert_close(solve_task_weights(phi, reward, l2=0.5), expected)

    def test_per_task(self):
        phi, reward = torch.randn(90, 3, dtype=torch.float64), torch.randn(90, dtype=torch.float64)
        task = torch.arange(90) % 3
        w = fit_task_weights(phi, reward, task)
        for i in range(3):
            expected = torch.linalg.lstsq(phi[task == i], reward[task == i, None]).solution
            torch.testing.assert_close(w[i], expected.squeeze(-1))

    def test_errors(self):
        with pytest.raises(ValueError, match="rows"):
            solve_task_weights(torch.randn(5, 2), torch.randn(4))
        with pytest.raises(ValueError, match="task 1 has no transitions"):
            fit_task_weights(torch.randn(4, 2), torch.randn(4), torch.tensor([0, 0, 2, 2]))


class TestRewardMetrics:
    def test_values(self):
        r = torch.randn(100, 1)
        assert reward_metrics(r, r) == {"mse": 0.0, "r2": 1.0}
        assert abs(reward_metrics(torch.full_like(r, r.mean().item()), r)["r2"]) < 1e-6
        with pytest.raises(ValueError, match="differ in shape"):
            reward_metrics(r.squeeze(-1), r)


class TestOneHome:
    @pytest.mark.parametrize(
        ("module", "names"),
        [
            (acsf_torchrl.objectives, ("fit_task_weights", "reward_metrics", "solve_task_weights")),
            (
                acsf_torchrl.objectives.decomposition,
                ("fit_task_weights", "reward_metrics", "solve_task_weights"),
            ),
            (acsf_torchrl.transfer, ("infer_goal", "infer_task_weights")),
            (acsf_torchrl.transfer.task_inference, ("infer_goal", "infer_task_weights")),
        ],
    )
    def test_published_names_are_this_modules_functions(self, module, names):
        import acsf_torchrl.task_inference as home

        for name in names:
            assert getattr(module, name) is getattr(home, name), f"{module.__name__}.{name}"
            assert getattr(home, name).__module__ == "acsf_torchrl.task_inference"
