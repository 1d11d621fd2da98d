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
