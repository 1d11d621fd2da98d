"""Every hostile case of benchmarks/robustness_cases.py gets its outcome; the page lists them all."""

from __future__ import annotations

import re

import pytest

from benchmarks.robustness_actions import BAD, CATEGORIES, ROOT, Workspace, expect_error
from benchmarks.robustness_cases import CASES, Case

PAGE = ROOT / "docs" / "results" / "robustness.md"


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> Workspace:
    # one per module: the damaged-checkpoint cases share one trained run; the config cases run
    # the recipe in this process (their command line is tested in tests/recipes)
    return Workspace(tmp_path_factory.mktemp("robustness"), in_process=True)


class TestRobustnessCases:
    @pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
    def test_case_gets_its_outcome(self, case: Case, workspace: Workspace):
        outcome = case.run(workspace)
        assert outcome.category == case.expected, outcome.message

    def test_catalogue_expects_no_bad_outcome(self):
        assert len({c.name for c in CASES}) == len(CASES)
        for case in CASES:
            assert case.expected in CATEGORIES and case.expected not in BAD, case.name
            # an outcome short of a clear one says why and where its fix belongs
            assert bool(case.note) == (case.expected == "confusing error"), case.name


class TestRobustnessPage:
    def test_page_has_one_row_per_case_with_its_expected_outcome(self):
        rows = re.findall(r"^\| `(\w+)` \| .*? \| ([a-z +]+) \| ", PAGE.read_text(), re.M)
        assert [name for name, _ in rows] == [c.name for c in CASES]
        for (_, outcome), case in zip(rows, CASES, strict=True):
            assert outcome == case.expected, case.name

    def test_page_summary_shows_no_bad_outcome(self):
        text = PAGE.read_text()
        for category in BAD:
            assert re.search(rf"\b0 {category}\b", text), category


class TestClassifiers:
    def test_an_accepted_input_is_garbage_and_an_unnamed_error_confusing(self):
        assert expect_error(lambda: 1, "x=0").category == "silent garbage"
        assert expect_error(lambda: 1 / 0, r"ValueError: x=0").category == "confusing error"
        named = expect_error(lambda: int("x=0"), r"ValueError: .*x=0")
        assert named.category == "clear error" and "x=0" in named.message
