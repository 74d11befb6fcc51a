"""Each style's stop gap acts at both kinds of stop: SUMO reads `jmStoplineGapMinor` at a priority_stop
and `jmStoplineGap` at an allway_stop, so a preset must carry both (sumo_net/build.py STYLE_PRESETS)."""

from __future__ import annotations

import pytest

from irl.demos.sumo_drivers import generate, plan_episodes
from sumo_net import RolloutPool
from sumo_net.build import RoadLayout, build_scenario

GAP_ATTRIBUTE = {"priority_stop": "jmStoplineGapMinor", "allway_stop": "jmStoplineGap"}
"""The vType attribute SUMO reads at each stop type."""

TOLERANCE = 0.3
"""m: how close the halt comes to the drawn gap (SUMO halts within a step's travel of it)."""


@pytest.mark.parametrize("stop_type", sorted(GAP_ATTRIBUTE))
@pytest.mark.parametrize("style", ["normal", "conservative"])
def test_a_styles_drawn_stop_gap_is_where_it_halts(tmp_path, stop_type, style):
    road = build_scenario(
        tmp_path / stop_type, RoadLayout(approach=120.0, after=20.0, stop_type=stop_type)
    )
    plan = plan_episodes(str(road.folder), style, episodes=3, bad=0, speeds_kmh=(30.0, 50.0), seed=4)
    with RolloutPool(workers=0) as pool:
        trajectories = generate(plan, pool, progress=None)
    for episode, trajectory in zip(plan, trajectories, strict=True):
        gap = float(episode.driver[GAP_ATTRIBUTE[stop_type]])
        assert trajectory.outcome == "stopped"
        assert trajectory.d_final == pytest.approx(gap, abs=TOLERANCE), (gap, trajectory.d_final)
