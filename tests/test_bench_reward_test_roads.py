"""bench/reward_test_roads.py's report: a run's section goes on top of the earlier ones, which are kept,
and the cases' times to stop it quotes are measured, each case's drivers at their median."""

from __future__ import annotations

import pandas as pd

from bench.reward_test_roads import TITLE, earlier_sections, stop_times


def test_a_rerun_keeps_the_earlier_sections(tmp_path):
    report = tmp_path / "reward_test_roads.md"
    assert earlier_sections(report) == ""  # no report yet
    report.write_text(f"{TITLE}\n\n## A run\n\ntext\n\n## An older run, by hand\n")
    assert earlier_sections(report) == "\n## A run\n\ntext\n\n## An older run, by hand\n"
    report.write_text("## No title\n")
    assert earlier_sections(report) == "## No title\n"  # kept whole


def test_the_times_to_stop_are_the_cases_medians():
    """2 cases × 3 drivers per style, case by case: case medians 50 and 62 s (conservative), 48 and
    70 s (aggressive)."""
    calm = pd.DataFrame({"time_to_stop_s": [49.0, 50.0, 90.0, 61.0, 62.0, 63.0]})
    bold = pd.DataFrame({"time_to_stop_s": [48.0, 47.0, 48.5, 70.0, 10.0, 71.0]})
    references = {"drawn": {"conservative": calm, "aggressive": bold}}
    assert stop_times(references, 2) == (48.0, 70.0)
