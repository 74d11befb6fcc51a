"""The optimum of girl.json as a built-in policy of `apprentice evaluate`, and the headline table."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest

from apprentice.cli.main import main
from apprentice.evaluation.headline import headline_table
from apprentice.evaluation.resolve import load_run, resolve_policies
from apprentice.evaluation.results import load_metrics
from apprentice.report.build import write_report
from tests.helpers import write_fixed_girl

SHORT_ROAD = """
name = "short"
[[grid]]
family = "unseen"
speeds_kmh = [40, 50]
approach_m = [120]
after_m = 40
limits = [[0, 50]]
"""


@pytest.fixture(scope="module")
def girl_run(tmp_path_factory):
    """A run that holds only a girl.json (fixed weights, as tests/apprentice/test_evaluation.py's):
    its policies are SUMO's driver and the optimum."""
    folder = tmp_path_factory.mktemp("girl-run")
    write_fixed_girl(folder)
    return folder


@pytest.fixture(scope="module")
def evaluated(girl_run, tmp_path_factory):
    """The run's default policies on two starts of a short road, evaluated twice (the second from the
    cached plan): the two output folders. The first rolls out in a worker process (the plan travels
    to it), the second in this process: one pool start (seconds of imports) rather than two."""
    batch = tmp_path_factory.mktemp("batch") / "short.toml"
    batch.write_text(SHORT_ROAD)
    outs = []
    for name, workers in (("first", "1"), ("again", "0")):
        out = tmp_path_factory.mktemp(name)
        args = ["evaluate", "--run", str(girl_run), "--batch", str(batch), "--workers", workers]
        assert main([*args, "--out", str(out), "--full"]) == 0
        outs.append(out)
    return outs


def test_the_optimum_is_a_default_policy_of_a_run_with_a_girl_json(girl_run, tmp_path):
    names = [spec.name for spec in resolve_policies(load_run(girl_run), None)[0]]
    assert names == ["sumo", "optimum"]
    _, notes = resolve_policies(load_run(tmp_path), None)
    assert any(note.startswith("optimum: absent (no") for note in notes)


def test_the_optimum_is_planned_once_per_road_and_drives_the_same_from_the_cache(girl_run, evaluated):
    first, again = (json.loads((out / "evaluation.json").read_text()) for out in evaluated)
    assert len(list((girl_run / "optimum").glob("*.npz"))) == 1
    assert first["optimum_plans_s"] > again["optimum_plans_s"]
    tables = [load_metrics(out / "metrics.csv") for out in evaluated]
    optimum = [t[t["policy"] == "optimum"].drop(columns="scenario") for t in tables]
    pd.testing.assert_frame_equal(optimum[0].reset_index(drop=True), optimum[1].reset_index(drop=True))
    assert (optimum[0]["outcome"] != "error").all()


def test_the_headline_has_every_policy_and_the_gaps_to_sumos_driver(evaluated, capsys):
    headline = pd.read_csv(evaluated[0] / "headline.csv")
    assert list(headline["policy"]) == ["optimum", "sumo"]
    sumo = headline.set_index("policy").loc["sumo"]
    assert sumo["cruise_ratio_gap"] == 0 and sumo["success_unseen"] == 1.0
    assert math.isnan(sumo["success_seen"])  # the batch has no seen family


def test_the_report_leads_with_the_headline(girl_run, evaluated, tmp_path):
    _, markdown = write_report(load_run(girl_run), evaluated[0], tmp_path / "report")
    text = markdown.read_text()
    assert text.index("## Headline") < text.index("## Summary")
    assert "the optimum of ω" in text


def _row(policy: str, case: str, family: str, **values) -> dict:
    base = {"policy": policy, "case_id": case, "family": family, "error": "", "outcome": "stopped"}
    base |= {"success": True, "cruise_ratio": 1.0, "peak_braking_ms2": 2.0}
    return base | {"stop_distance_m": 2.0, "time_to_stop_s": 30.0} | values


def test_a_gap_is_the_difference_of_medians_on_the_cases_both_ran():
    metrics = pd.DataFrame(
        [
            _row("sumo", "a", "seen"),
            _row("sumo", "b", "unseen", peak_braking_ms2=4.0),
            _row("sumo", "c", "unseen", peak_braking_ms2=100.0),  # ddpg has no c: not compared
            _row("ddpg", "a", "seen", peak_braking_ms2=3.0, success=False),
            _row("ddpg", "b", "unseen", peak_braking_ms2=5.0, time_to_stop_s=math.nan),
        ]
    )
    table = headline_table(metrics).set_index("policy")
    assert list(table.index) == ["ddpg", "sumo"]
    ddpg = table.loc["ddpg"]
    assert ddpg["peak_braking_ms2_gap"] == pytest.approx(1.0)  # median 4 − median 3
    assert ddpg["peak_braking_ms2_gap_rel"] == pytest.approx(1.0 / 3.0)
    assert ddpg["time_to_stop_s_gap"] == 0.0  # on case a, the one both stopped in
    assert ddpg["success_seen"] == 0.0 and ddpg["success_unseen"] == 1.0
