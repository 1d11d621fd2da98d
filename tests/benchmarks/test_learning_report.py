"""The learning report's section on the speed settings (issue 17): absent before their runs,
their tables beside the one-env rows after, wall times from the fresh runs only."""

import learning_plan
import learning_report


def rows(success: float) -> dict:
    return {
        (f, split): {"success": success, "return": -success}
        for f in (10_000, 20_000, 30_000)
        for split in learning_plan.REACHER_SPLITS
    }


def test_speed_settings_section(tmp_path, monkeypatch):
    monkeypatch.setattr(learning_plan, "RUNS", tmp_path)
    results = {"acsf_metric_ln": {0: rows(0.5)}, "sac_ln": {0: rows(0.25)}}
    assert learning_report._speed_settings_lines(results, [10_000, 30_000]) == []
    results["sac_ln_envs8"] = {0: rows(0.75)}
    (tmp_path / "timings.csv").write_text(
        "method,seed,frames,resumed,wall_s,rc,done,at\n"
        "sac_ln_envs8,0,30000,False,120,0,True,x\n"
        "sac_ln_envs8,1,30000,True,10,0,True,x\n"  # resumed: not a whole run's time
        "sac_ln_envs8,2,30000,False,240,0,False,x\n"  # killed: not done
    )
    text = "\n".join(learning_report._speed_settings_lines(results, [10_000, 30_000]))
    assert text.startswith("## The speed settings")
    assert "`sac_ln_envs8` 2.0 min (n=1)" in text
    assert "acsf_metric_ln_envs8` " not in text.split("Median wall time")[1]  # no run: no time
    assert "### 10k frames" in text and "### 30k frames" in text and "### 20k" not in text
    assert "| sac_ln_envs8 | 1 (0) | -0.8 | 0.75 | -0.8 | 0.75 |" in text
    assert text.index("| sac_ln |") < text.index("| sac_ln_envs8 |")
