"""SUMO's drivers as demonstrators: the styles differ as named, the bad kinds do what they say."""

from __future__ import annotations

import pandas as pd
import pytest

from sumo_net.dynamics import G


def good(table: pd.DataFrame) -> pd.DataFrame:
    return table[table["label"] == "good"]


def test_styles_differ_as_named(metrics):
    braking = {s: good(m)["peak_braking"].mean() for s, m in metrics.items()}
    assert braking["aggressive"] > braking["normal"] > braking["conservative"]
    speed = {s: good(m)["mean_speed"].mean() for s, m in metrics.items()}
    assert speed["conservative"] < speed["normal"]


@pytest.mark.parametrize("style", ["normal", "conservative"])
def test_good_normal_and_conservative_episodes_are_successes(metrics, style):
    table = good(metrics[style])
    assert len(table) == 12 and table["success"].all(), table[~table["success"]]


def test_good_aggressive_episodes_stop_in_the_window(metrics):
    table = good(metrics["aggressive"])
    assert (table["outcome"] == "stopped").all()
    assert table["stop_distance"].between(0.0, 5.0).all()


def test_bad_kinds_do_what_they_say(metrics):
    table = pd.concat(metrics.values())
    bad = table[table["label"] == "bad"]
    assert set(bad["bad_kind"]) == {"speeding", "late_braking", "short_stop"}
    assert (table.loc[table["label"] == "good", "bad_kind"] == "").all()
    speeding = bad[bad["bad_kind"] == "speeding"]
    assert speeding["peak_overspeed"].between(0.10, 0.20).all()
    late = bad[bad["bad_kind"] == "late_braking"]
    assert (late["peak_braking"] > 0.5 * G).all() and (late["outcome"] == "stopped").all()
    short = bad[bad["bad_kind"] == "short_stop"]
    assert short["stop_distance"].between(20.0, 60.0).all() and (short["outcome"] == "stopped").all()
