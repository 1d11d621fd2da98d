"""The learning report's section on the speed settings (issue 17): absent before their runs,
their tables beside the one-env rows after."""

import learning_plan
import learning_report


def rows(success: float) -> dict:
    return {
        (f, split): {"success": success, "return": -success}
        for f in (10_000, 20_000, 30_000)
        for split in learning_plan.REACHER_SPLITS
    }


def test_speed_settings_section():
    results = {"acsf_metric_ln": {0: rows(0.5)}, "sac_ln": {0: rows(0.25)}}
    assert learning_report._speed_settings_lines(results, [10_000, 30_000]) == []
    results["sac_ln_envs8"] = {0: rows(0.75)}
    text = "\n".join(learning_report._speed_settings_lines(results, [10_000, 30_000]))
    assert text.startswith("## The speed settings")
    assert "### 10k frames" in text and "### 30k frames" in text and "### 20k" not in text
    assert "| sac_ln_envs8 | 1 (0) | -0.8 | 0.75 | -0.8 | 0.75 |" in text
    assert text.index("| sac_ln |") < text.index("| sac_ln_envs8 |")
