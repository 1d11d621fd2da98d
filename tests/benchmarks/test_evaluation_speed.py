"""evaluation_speed.py's page: each row's speed-up, and a success that differs stands out."""

from __future__ import annotations

import evaluation_speed


def row(success_batched: float) -> dict:
    return {
        "episodes": 24,
        "one_by_one": {"return": -0.25, "success": 1.0, "final_distance": 0.01, "seconds": 20.0},
        "batched": {
            "return": -0.25 + 1e-7,
            "success": success_batched,
            "final_distance": 0.01,
            "seconds": 2.5,
        },
    }


def test_rows_give_the_speed_up_and_mark_a_success_that_differs():
    page = evaluation_speed.report({"run_s0": {"3/train": row(1.0), "3/test": row(0.75)}})
    assert "| run_s0 | 3/train | 24 | 20.0 | 2.5 | 8.0x | 1.000 | -0.2500 | 1.0e-07 |" in page
    assert "| **1.000 vs 0.750** |" in page
