"""The HalfCheetah benchmark's bookkeeping and report (benchmarks/halfcheetah.py) on fake runs.
The benchmark itself trains for hours and is not run here (its --dry-run is the smoke test)."""

from __future__ import annotations

import halfcheetah as hc


def write_eval(run: hc.Run, rows: list[tuple[int, str, float, float]]) -> None:
    run.run_dir.mkdir(parents=True, exist_ok=True)
    agent = "sfsac" if run.name == "sfsac" else "sac"
    lines = ["frames,agent,policy,w_forward,w_ctrl,return"]
    lines += [f"{f},{agent},{p},{w},1.0,{r}" for f, p, w, r in rows]
    (run.run_dir / "eval.csv").write_text("\n".join(lines) + "\n")


class TestHalfCheetahBenchmark:
    def test_plan_order_and_done(self, tmp_path):
        runs = hc.plan(1000, tmp_path)
        assert [(r.name, r.seed) for r in runs[:3]] == [
            ("sfsac", 0),
            ("sac_backward", 0),
            ("sac_forward", 0),
        ]
        write_eval(runs[0], [(500, "conditioned", 1.0, 3.0)])
        assert hc.frames_done(runs[0]) == 500 < runs[0].frames

    def test_report_uses_final_rows_of_finished_runs_only(self, tmp_path):
        sf0, back, fwd, sf1, sf2 = hc.plan(1000, tmp_path)
        write_eval(sf0, [(500, "conditioned", -1.0, 1.0), (1000, "conditioned", -1.0, 80.0)])
        write_eval(sf1, [(1000, "conditioned", -1.0, 100.0), (1000, "gpi", -1.0, 90.0)])
        write_eval(sf2, [(500, "conditioned", -1.0, 5.0)])  # unfinished: left out
        write_eval(back, [(1000, "sac_backward", -1.0, 200.0)])
        write_eval(fwd, [(1000, "sac_forward", 1.0, -50.0)])  # negative: no ratio
        out = tmp_path / "report.md"
        text = hc.write_report([sf0, fwd, back, sf1, sf2], out)
        assert out.read_text() == text
        assert "| (-1, 1) | 90 ± 14 (n=2) | 90 (n=1) | 200 (n=1) | 0.45 |" in text
        assert "| (1, 1) | - | - | -50 (n=1) | - |" in text
        assert "Runs not finished yet: sfsac s2." in text

    def test_a_killed_run_continues_its_checkpoint_and_one_without_starts_again(
        self, tmp_path, monkeypatch
    ):
        from acsf_torchrl.checkpoint import save_run_checkpoint

        commands = []

        def fake_run(cmd, **kwargs):
            commands.append(cmd)
            return type("Done", (), {"returncode": 0})()

        monkeypatch.setattr(hc.subprocess, "run", fake_run)
        with_ckpt, without = hc.plan(1000, tmp_path)[:2]
        save_run_checkpoint(with_ckpt.run_dir / "checkpoint", {"frames": 500})
        (without.run_dir / "logs").mkdir(parents=True)  # killed before its first checkpoint
        with (tmp_path / "log.txt").open("w") as log:
            hc.execute(with_ckpt, [], log)
            hc.execute(without, [], log)
        assert commands[0][-1] == "resume=true" and with_ckpt.run_dir.is_dir()
        assert "resume=true" not in commands[1] and not without.run_dir.exists()

    def test_gpi_scoring_section_pairs_the_scorings_and_checks_the_rebuilt_actor(self, tmp_path):
        sf0, back, fwd, sf1, sf2 = hc.plan(1000, tmp_path)
        runs = [sf0, back, fwd, sf1, sf2]
        assert hc.gpi_scoring_lines(runs, tmp_path / "gpi_scoring.csv") == []  # not run yet
        write_eval(sf1, [(1000, "conditioned", -1.0, 100.0)])
        write_eval(sf2, [(1000, "conditioned", -1.0, 50.0)])
        lines = ["seed,frames,policy,w_forward,w_ctrl,return"]
        for seed, cond, hard, soft in ((1, 100.0, 10.0, 90.0), (2, 53.0, 30.0, 70.0)):
            lines += [
                f"{seed},1000,conditioned,-1.0,1.0,{cond}",
                f"{seed},1000,gpi_entropy_weight=0,-1.0,1.0,{hard}",
                f"{seed},1000,gpi_entropy_weight=1,-1.0,1.0,{soft}",
            ]
        (tmp_path / "gpi_scoring.csv").write_text("\n".join(lines) + "\n")
        text = "\n".join(hc.gpi_scoring_lines(runs, tmp_path / "gpi_scoring.csv"))
        assert "| (-1, 1) | 76 ± 33 (n=2) | 20 ± 14 (n=2) | 80 ± 14 (n=2) | - |" in text
        assert "| (1, 1) | - | - | - | - |" in text
        assert "seeds 1, 2" in text
        assert "by at most 3.0 over 2 sets of episodes" in text  # seed 2: 53 against 50
