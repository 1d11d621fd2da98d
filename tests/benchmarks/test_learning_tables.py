"""The learning report's window mean: every evaluation in the window, seeds that reached its end."""

from learning_tables import mean_at, window_mean


def rows(successes: dict[int, float], split: str = "reach-v3") -> dict:
    return {(f, split): {"success": s, "return": 10 * s} for f, s in successes.items()}


class TestWindowMean:
    def test_averages_the_window_over_finished_seeds_only(self):
        results = {
            "m": {
                0: rows({50_000: 0.0, 60_000: 1.0, 80_000: 0.6, 100_000: 0.8}),
                1: rows({60_000: 0.2, 80_000: 0.4, 100_000: 0.0}),
                2: rows({60_000: 1.0, 80_000: 1.0}),  # not at 100k yet: left out
            }
        }
        mean, seeds = window_mean(results, "m", 60_000, 100_000, "reach-v3")
        assert seeds == 2
        assert abs(mean - (1.0 + 0.6 + 0.8 + 0.2 + 0.4 + 0.0) / 6) < 1e-12
        assert mean_at(results, "m", 100_000, "reach-v3") == (0.4, 2)
        assert window_mean(results, "m", 60_000, 100_000, "door-close-v3") == (None, 0)
        assert window_mean(results, "other", 60_000, 100_000, "reach-v3") == (None, 0)
        returns = window_mean(results, "m", 60_000, 100_000, "reach-v3", "return")[0]
        assert abs(returns - 10 * mean) < 1e-9


class TestMetaWorldTargets:
    def test_each_acsf_is_judged_against_the_sac_with_its_inputs(self):
        from learning_report import mw_targets

        def both(success_reach, success_door):
            return {
                **rows({100_000: success_reach}, "reach-v3"),
                **rows({100_000: success_door}, "door-close-v3"),
            }

        results = {
            "mw_acsf_residual_metric_ln_stdin": {0: both(1.0, 1.0), 1: both(0.8, 1.0)},
            "mw_sac_ln_stdin": {0: both(0.8, 0.6), 1: both(1.0, 1.0)},
            # raw-input SAC better than the stdin ACSF: must not be what the stdin row reads
            "mw_sac_ln": {0: both(1.0, 1.0), 1: both(1.0, 1.0)},
            "mw_acsf_residual_metric_ln": {0: both(0.6, 1.0)},  # one seed: not judged
        }
        lines = "\n".join(mw_targets(results))
        assert (
            "`mw_acsf_residual_metric_ln_stdin` >= `mw_sac_ln_stdin` on both tasks: met"
            " (reach-v3 0.90 (n=2) vs 0.90 (n=2); door-close-v3 1.00 (n=2) vs 0.80 (n=2))"
        ) in lines
        assert (
            "`mw_acsf_residual_metric_ln` >= `mw_sac_ln` on both tasks: not measured yet" in lines
        )
        results["mw_sac_ln_stdin"][0] = both(1.0, 1.0)  # SAC now higher on reach
        assert "`mw_sac_ln_stdin` on both tasks: **missed**" in "\n".join(mw_targets(results))


class TestHeldOutTarget:
    def test_ties_from_another_summation_order_are_ties_and_the_rest_is_counted(self):
        from learning_targets import targets

        evals = range(10_000, 105_000, 5_000)
        # equal means of other seed values (this page's 100k row): a few ulps apart, a tie
        acsf = {
            s: rows(dict.fromkeys(evals, v), "test") for s, v in enumerate((1.0, 11 / 12, 11 / 12))
        }
        sac = {s: rows(dict.fromkeys(evals, v), "test") for s, v in enumerate((1.0, 1.0, 10 / 12))}
        sac[0][(50_000, "test")]["success"] = 0.5  # ACSF above at 50k
        sac[2][(90_000, "test")]["success"] = 1.0  # ACSF below at 90k
        assert sum(v["success"] for v in (r[(10_000, "test")] for r in acsf.values())) != sum(
            v["success"] for v in (r[(10_000, "test")] for r in sac.values())
        )
        line = next(
            x for x in targets({"a": acsf, "s": sac}, "a", "s", ()) if "every evaluation" in x
        )
        # 0.056 below, the standard error of the difference 0.028 (ACSF's seeds vary, SAC's not)
        assert (
            "**missed** (19 evaluations, up to 100k; below at 90k (0.94 vs 1.00, 2.0 SE);" in line
        )
        assert "above at 1, equal at 17;" in line
