"""The learning report's sections on variants of the default (the speed settings, what the
networks read): absent before their runs, their tables beside the default rows after."""

import learning_plan
import learning_variants


def rows(success: float) -> dict:
    return {
        (f, split): {"success": success, "return": -success}
        for f in (10_000, 20_000, 30_000)
        for split in learning_plan.REACHER_SPLITS
    }


def test_speed_settings_section():
    results = {"acsf_metric_ln": {0: rows(0.5)}, "sac_ln": {0: rows(0.25)}}
    assert learning_variants.speed_settings_lines(results, [10_000, 30_000]) == []
    results["sac_ln_envs8"] = {0: rows(0.75)}
    text = "\n".join(learning_variants.speed_settings_lines(results, [10_000, 30_000]))
    assert text.startswith("## The speed settings")
    assert "### 10k frames" in text and "### 30k frames" in text and "### 20k" not in text
    assert "| sac_ln_envs8 | 1 (0) | -0.8 | 0.75 | -0.8 | 0.75 |" in text
    assert text.index("| sac_ln |") < text.index("| sac_ln_envs8 |")


def test_inputs_section():
    results = {"acsf_metric_ln": {0: rows(0.5)}, "sac_ln": {0: rows(0.25)}}
    assert learning_variants.input_lines(results, [10_000]) == []
    results["acsf_metric_ln_stdin"] = {0: rows(0.75), 1: rows(0.25)}
    text = "\n".join(learning_variants.input_lines(results, [10_000]))
    assert text.startswith("## What the networks read")
    assert "| acsf_metric_ln_stdin | 2 (0,1) | -0.5 ± 0.4 | 0.50 ± 0.35 |" in text
    assert text.index("| acsf_metric_ln |") < text.index("| acsf_metric_ln_stdin |")


def test_inputs_section_shows_the_recipe_default_figure_under_its_targets():
    results = {"acsf_metric_ln_stdin": {0: rows(0.75)}}
    text = "\n".join(learning_variants.input_lines(results, [10_000]))
    assert "![recipe default" not in text
    text = "\n".join(learning_variants.input_lines(results, [10_000], "curves.png"))
    default = f"Targets of the recipe default `{learning_plan.RECIPE_DEFAULT.name}`"
    before = "The same targets of `acsf_metric_ln_stdin_goal_base` (the default until"
    assert text.index(default) < text.index(before) < text.index("(curves.png)")
    assert text.index("(curves.png)") < text.index("### 10k frames")
    figure = [m.name for m in learning_variants.RECIPE_FIGURE]
    assert figure[:2] == [learning_plan.RECIPE_DEFAULT.name, learning_plan.RECIPE_SAC.name]


def test_inputs_section_sets_the_defaults_beside_the_faster_target_sac_once_it_ran():
    results = {"acsf_metric_ln_stdin_goal_base": {0: rows(0.75)}}
    assert "against `sac_ln_stdin_tau`" not in "\n".join(
        learning_variants.input_lines(results, [10_000])
    )
    results["sac_ln_stdin_tau"] = {0: rows(1.0)}
    text = "\n".join(learning_variants.input_lines(results, [10_000]))
    block = text[text.index("`acsf_metric_ln_stdin_goal_base` against `sac_ln_stdin_tau`") :]
    # the default is below this SAC at every evaluation: the block says so
    assert "held-out success >= `sac_ln_stdin_tau`'s at every evaluation" in block
    assert "**missed**" in block.split("\n\n")[1]


def test_seeds_past_the_targets_show_in_their_own_section_and_not_in_the_targets():
    default, sac = learning_plan.RECIPE_DEFAULT.name, learning_plan.RECIPE_SAC.name
    results = {default: {s: rows(0.5) for s in (0, 1, 2)}, sac: {s: rows(0.5) for s in (0, 1, 2)}}
    assert learning_variants.extra_seed_lines(results) == []
    results[default][3] = rows(0.0)
    text = "\n".join(learning_variants.extra_seed_lines(results))
    assert text.startswith("### More seeds to 30k")
    assert f"`{default}` against `{sac}`, held-out: 10k 0.38 (n=4) vs 0.50 (n=3)" in text
    assert "(below at 10k, 20k, 30k)." in text
    assert f"| {default} | 4 (0,1,2,3) |" in text
    # the targets read seeds 0-2 only: there the default ties SAC at every evaluation
    held_out = next(
        line
        for line in learning_variants.targets(results, default, sac, ())
        if line.startswith("- held-out success >=")
    )
    assert "below at none" in held_out


def test_the_defaults_targets_on_five_seeds_wait_for_every_run_to_reach_100k():
    default, sac = learning_plan.RECIPE_DEFAULT.name, learning_plan.RECIPE_SAC.name

    def runs(success, frames):
        return {
            (f, split): {"success": success, "return": -success}
            for f in range(10_000, frames + 1, 10_000)
            for split in learning_plan.REACHER_SPLITS
        }

    results = {
        default: {s: runs(1.0, 100_000 if s < 3 else 30_000) for s in range(5)},
        sac: {s: runs(1.0, 100_000 if s < 3 else 30_000) for s in range(5)},
    }
    assert learning_variants.more_seed_target_lines(results) == []  # seeds 3-4 still at 30k
    results[default][3] = runs(1.0, 100_000)
    text = "\n".join(learning_variants.more_seed_target_lines(results))
    assert text.startswith("### The default's targets on seeds 0-4")
    assert f"Still short of 100k: `{default}` s4 (30k), `{sac}` s3 (30k), `{sac}` s4 (30k)." in text
    assert "- held-out" not in text  # not judged on a partial set
    # all ten at 100k: judged on 5 seeds; seed 4 of the default below SAC at 40k
    for name in (default, sac):
        results[name] = {s: runs(1.0, 100_000) for s in range(5)}
    results[default][4][(40_000, "test")]["success"] = 0.5
    text = "\n".join(learning_variants.more_seed_target_lines(results))
    assert "Still short" not in text
    held_out = next(line for line in text.splitlines() if line.startswith("- held-out success >="))
    assert "**missed**" in held_out and "below at 40k (0.90 vs 1.00" in held_out
    assert "n=5" in text
