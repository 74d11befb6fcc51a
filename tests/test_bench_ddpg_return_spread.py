"""bench/ddpg_return_spread.py: the runs of one reward, one row per DDPG actor, sorted by the return
gap, each judged against issue 24's DDPG targets."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from bench.ddpg_return_spread import report, same_reward_runs
from tests.helpers import ROOT


def _numbers(optimum: float, ddpg: float, seen: float, unseen: float, ran: int) -> dict:
    gap = (optimum - ddpg) / abs(optimum) if not math.isnan(ddpg) else math.nan
    return {
        "optimum_seen_return": optimum,
        "ddpg_seen_return": ddpg,
        "ddpg_seen_success": seen,
        "ddpg_unseen_success": unseen,
        "ddpg_ran_stop": ran,
        "ddpg_return_gap_rel": gap,
    }


RESULTS = {
    "runs/ref": _numbers(-1.0, -1.04, 0.99, 0.98, 0),
    "runs/copy": _numbers(-1.0, -1.04, 0.99, 0.98, 0),  # the same actor retrained
    "runs/close": _numbers(-1.0, -1.02, 0.99, 0.96, 0),  # meets every target
    "runs/signs": _numbers(-1.0, -1.01, 0.99, 0.99, 2),  # the least gap, but it runs the sign
    "runs/other_reward": _numbers(-2.0, -2.001, 1.0, 1.0, 0),
    "runs/no_ddpg": _numbers(-1.0, math.nan, math.nan, math.nan, 0),
}


def test_one_row_per_actor_of_the_reference_reward_sorted_by_gap():
    table = same_reward_runs(RESULTS, "runs/ref")
    assert table["run"].tolist() == ["runs/signs", "runs/close", "runs/ref"]
    assert table["same actor"].tolist() == ["", "", "runs/copy"]
    assert table["gap %"].tolist() == ["1.00", "2.00", "4.00"]
    assert table["meets"].tolist() == ["no", "yes", "no"]


def test_the_report_counts_the_actors_within_the_gap_and_meeting_every_target():
    summary = report(same_reward_runs(RESULTS, "runs/ref"), "runs/ref", "commit abc, 2026-12-25")[4]
    assert summary.startswith("3 distinct DDPG actors on runs/ref's reward")
    assert "least 1.00 %" in summary and "within 3 %: 2;" in summary
    assert summary.endswith("the gap within 3 %): 1.")


@pytest.mark.parametrize("reference", ["runs/none_such", "runs/fr_cbc"])  # fr_cbc: benched without DDPG
def test_a_reference_without_ddpg_and_the_optimum_is_refused_in_one_line(reference):
    before = (ROOT / "bench/ddpg_return_spread.md").read_bytes()
    script = [sys.executable, "bench/ddpg_return_spread.py", "--reference", reference]
    done = subprocess.run(script, cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert last.endswith(f"no run {reference!r} with DDPG and the optimum")
    assert (ROOT / "bench/ddpg_return_spread.md").read_bytes() == before
