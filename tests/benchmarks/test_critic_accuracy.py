"""benchmarks/critic_accuracy.py's arithmetic, its per-run result cache and its page (the rollouts need
trained checkpoints and are not run here)."""

from __future__ import annotations

import json

import critic_accuracy as ca
import pytest
import torch
from critic_accuracy_report import write_report


def result(frames: int, **extra) -> dict:
    split = {"q_hat": 1.0, "q_mc": -1.0, "abs_err": 2.0, "corr": 0.1, "twin_agreement": 0.5}
    return {
        "agent": "acsf",
        "frames": frames,
        "updates": 100,
        "splits": {"train": dict(split), "held-out": dict(split)},
        "twin_rule": "feature_mean",
        "features": "learned",
        "entropy_in": "separate",
        "gamma": 0.99,
        **extra,
    }


def dropc_run(held_out: dict) -> dict:
    """A saved drop-constant run (tau 0.005, 49100 updates) with ``held_out`` as its one split."""
    return {
        "frames": 100_000,
        "features": "handcrafted, drop_constant",
        "twin_rule": "q",
        "entropy_in": "separate",
        "gamma": 0.99,
        "updates": 49_100,
        "tau": 0.005,
        "splits": {"held-out": held_out},
    }


def test_discounted_tail_matches_the_sum():
    torch.manual_seed(0)
    x, gamma = torch.randn(7, 3), 0.9
    got = ca.discounted_tail(x, gamma, 4)
    want = torch.stack([sum(gamma ** (k - t) * x[k] for k in range(t, 7)) for t in range(4)])
    torch.testing.assert_close(got, want)


class TestSoftReturn:
    def setup_method(self):
        torch.manual_seed(0)
        self.phi, self.log_prob, self.w = torch.randn(9, 4), torch.randn(9), torch.randn(4)
        self.kw = {"alpha": 0.1, "gamma": 0.9, "n": 5}

    def test_bonus_of_the_next_state(self):
        got = ca.soft_return(self.phi[:, 0], self.log_prob, **self.kw)
        a, g = self.kw["alpha"], self.kw["gamma"]
        step = self.phi[:, 0] + g * torch.cat([-a * self.log_prob[1:], torch.zeros(1)])
        want = torch.stack([sum(g ** (k - t) * step[k] for k in range(t, 9)) for t in range(5)])
        torch.testing.assert_close(got, want)
        no_bonus = ca.soft_return(self.phi, self.log_prob, **self.kw, bonus_weight=0.0)
        torch.testing.assert_close(no_bonus, ca.discounted_tail(self.phi, 0.9, 5))

    def test_eq5_targets_agree_through_w(self):
        # eq. 5: each psi_d's target carries the bonus; Q = psi . w must then carry sum(w) of it
        per_feature = ca.soft_return(self.phi, self.log_prob, **self.kw, bonus_weight=1.0)
        q = ca.soft_return(self.phi @ self.w, self.log_prob, **self.kw, bonus_weight=self.w.sum())
        torch.testing.assert_close(per_feature @ self.w, q)


def test_within_goal_corr_ignores_a_bias_per_goal():
    q = torch.tensor([0.0, 1.0, 2.0])
    mc = [q - 1.0, q + 5.0]  # each goal's Q follows its returns, with a bias of its own
    q_hat = [q + 10.0, q]  # pooled: the high-Q goal is the low-return one
    pooled = torch.corrcoef(torch.stack([torch.cat(q_hat), torch.cat(mc)]))[0, 1]
    assert pooled < 0
    assert ca.within_goal_corr(q_hat, mc) == pytest.approx(1.0)


def test_goal_level_is_the_bias_per_goal():
    mc = [torch.randn(50), torch.randn(50)]
    biased = [mc[0] + 0.3, mc[1] - 0.1]  # all of the error a level per goal
    assert ca.goal_level(biased, mc) == pytest.approx(0.2)
    noisy = [mc[0] + torch.tensor([0.5, -0.5]).repeat(25), mc[1]]  # none of it
    assert ca.goal_level(noisy, mc) == pytest.approx(0.0, abs=1e-6)


def test_polyak_reach():
    gamma, tau = 0.99, 0.005
    assert ca.polyak_reach(0, gamma) == 0.0
    assert ca.polyak_reach(1, gamma) == pytest.approx(tau)  # (1 - (1 - tau/100)) * 100
    assert ca.polyak_reach(10**7, gamma) == pytest.approx(1 / (1 - gamma))


class TestCache:
    @pytest.fixture
    def run_dir(self, tmp_path):
        path = tmp_path / "acsf_learned_s0"
        path.mkdir()
        return path

    def test_saved_numbers_kept_without_a_checkpoint(self, run_dir, monkeypatch):
        (run_dir / ca.RESULT_NAME).write_text(json.dumps(result(30000)))
        monkeypatch.setattr(ca, "critic_vs_returns", lambda _: pytest.fail("measured"))
        assert ca.measure(run_dir)["frames"] == 30000

    def test_remeasured_only_when_the_checkpoint_is_newer(self, run_dir, monkeypatch):
        (run_dir / ca.RESULT_NAME).write_text(json.dumps(result(30000)))
        calls = []
        monkeypatch.setattr(ca, "critic_vs_returns", lambda d: calls.append(d) or result(100000))
        monkeypatch.setattr(ca, "checkpoint_frames", lambda _: 30000)
        assert ca.measure(run_dir)["frames"] == 30000 and not calls
        monkeypatch.setattr(ca, "checkpoint_frames", lambda _: 100000)
        assert ca.measure(run_dir)["frames"] == 100000 and calls == [run_dir]
        saved = json.loads((run_dir / ca.RESULT_NAME).read_text())
        assert saved["frames"] == 100000
        assert not list(run_dir.glob("*.tmp"))  # written atomically, nothing left behind
        assert ca.measure(run_dir)["frames"] == 100000 and len(calls) == 1  # as new: kept
        assert ca.measure(run_dir, again=True)["frames"] == 100000 and len(calls) == 2

    def test_page_marks_recovered_rows(self, tmp_path):
        out = tmp_path / "page.md"
        write_report(
            {"a_s0": result(100000), "b_s1": result(100000, source="from an old page")}, out
        )
        text = out.read_text()
        assert "| a_s0 | 100k | learned | feature_mean | separate | train |" in text
        # measured before the level per goal and corr within goals
        assert "| 2.00 | – | 0.10 | – | 0.50 |" in text
        assert "| b_s1 * | 100k |" in text
        assert text.rstrip().endswith("\\* from an old page.")


def test_q_error_parts_sum_to_the_q_error():
    g = torch.Generator().manual_seed(0)
    psi, mc = torch.randn(5, 4, generator=g), torch.randn(5, 3, generator=g)
    mc_h, w = torch.randn(5, generator=g), torch.randn(3, generator=g)
    parts = ca.q_error_parts(psi, mc, mc_h, w)
    q_error = (psi[:, :3] * w).sum(-1) + psi[:, 3] - ((mc * w).sum(-1) + mc_h)
    torch.testing.assert_close(parts.sum(-1), q_error)
    # a drift of one feature's psi against psi_H that keeps Q (as eq. 8's ||mu||^2, weight -1,
    # and psi_H can drift) moves that feature's part, not the sum
    drift = psi.clone()
    drift[:, 2] += 1.0
    drift[:, 3] -= w[2]
    moved = ca.q_error_parts(drift, mc, mc_h, w)
    torch.testing.assert_close(moved.sum(-1), q_error)
    assert not torch.allclose(moved[:, 2], parts[:, 2])


def test_page_tables_the_parts_of_the_level(tmp_path):
    split = {
        "q_hat": -0.3,
        "q_mc": -0.1,
        "abs_err": 0.2,
        "corr": 0.5,
        "goal_level": 0.2,
        "goal_bias": [-0.2],
        "goal_radius": [0.14],
        "psi_abs_err": [None, 1.0, 1.0, 0.5],
        "psi_scale": [None, 1.0, 1.0, 0.6],
        "psi_1": None,
        "level_parts": [None, 0.1, 0.1, 0.8, 0.9],
    }
    result = dropc_run(split)
    out = tmp_path / "page.md"
    write_report({"acsf_x_s0": result}, out)
    assert "| acsf_x_s0 | held-out | 0.20 | – | 0.10 | 0.10 | 0.80 | 0.90 |" in out.read_text()


def test_lagged_closed_form_table_reads_the_run_s_reach(tmp_path):
    split = {"q_hat": -0.3, "q_mc": -0.1, "abs_err": 0.19, "corr": 0.5, "goal_level": 0.18}
    lagged = {"abs_err_lagged_offset": 0.06, "goal_level_lagged_offset": 0.05}
    result = dropc_run({**split, **lagged})
    out = tmp_path / "page.md"
    # a run measured before the lagged readings were: no row, and no table for it alone
    write_report({"old_s0": {**result, "splits": {"held-out": split}}}, out)
    assert "c(g) lagged" not in out.read_text()
    write_report({"old_s0": {**result, "splits": {"held-out": split}}, "acsf_x_s0": result}, out)
    # reach = 1 - (1 - tau (1 - gamma))^U = 0.914 after 49100 updates at tau 0.005
    row = "| acsf_x_s0 | held-out | 0.005 | 0.914 | 0.19 | 0.06 | 0.18 | 0.05 |"
    assert row in out.read_text()
    assert "| old_s0 | held-out | 0.005 |" not in out.read_text()
