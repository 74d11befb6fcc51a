"""Mixed sets and driver ids: several styles, several drivers each, one draw of a style's parameters
per driver kept over its episodes; the `driver` column on every set, older sets read as one driver,
bad ids refused in one line."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from irl.demos.dataset import DemoError, DemoSet, EpisodeInfo, demo_meta
from irl.demos.generate import MixedSpec, generate_demos
from irl.demos.sumo_drivers import draw_ranges, plan_episodes, plan_mixed
from sumo_net import DEFAULT_SCENARIO, Scenario
from tests.helpers import apprentice_here

STYLES = ("normal", "aggressive", "conservative")
DRAWN = ("accel", "decel", "tau", "speedFactor")


def test_each_driver_keeps_one_draw_over_its_episodes():
    plan = plan_mixed(str(DEFAULT_SCENARIO), STYLES, 3, 4, 0, (25.0, 70.0), 5)
    assert len(plan) == 36
    by_driver: dict[str, list] = {}
    for episode in plan:
        by_driver.setdefault(episode.driver_id, []).append(episode)
    assert sorted(by_driver) == sorted(f"5-{n}" for n in range(9))
    ranges = {style: draw_ranges(Scenario.load(DEFAULT_SCENARIO), style) for style in STYLES}
    draws = set()
    for episodes in by_driver.values():
        assert len(episodes) == 4 and len({e.style for e in episodes}) == 1
        first = episodes[0].driver
        assert all(e.driver == first for e in episodes)  # fixed over its episodes
        for attribute in DRAWN:
            lo, hi = ranges[episodes[0].style][attribute]
            assert lo <= float(first[attribute]) <= hi
        draws.add(tuple(first[a] for a in DRAWN))
    assert len(draws) == 9  # each driver its own draw
    assert len({e.case.initial_speed for e in plan}) == 36  # starts still drawn per episode
    again = plan_mixed(str(DEFAULT_SCENARIO), STYLES, 3, 4, 0, (25.0, 70.0), 5)
    assert again == plan


def test_a_bad_episode_changes_only_itself():
    plan = plan_mixed(str(DEFAULT_SCENARIO), ("normal",), 2, 10, 6, (25.0, 70.0), 1)
    assert sum(bool(e.bad_kind) for e in plan) == 6
    for driver in ("1-0", "1-1"):
        good = [e.driver for e in plan if e.driver_id == driver and e.bad_kind != "speeding"]
        assert all(d == good[0] for d in good)


def test_mixed_set_on_two_roads_keeps_the_driver_over_both(limit_drop_scenario):
    roads = [str(DEFAULT_SCENARIO), str(limit_drop_scenario.folder)]
    plan = plan_mixed(roads, ("normal", "aggressive"), 2, 4, 0, (30.0, 50.0), 2)
    assert sorted(pd.Series([e.road for e in plan]).value_counts().tolist()) == [8, 8]
    for driver in {e.driver_id for e in plan}:
        mine = [e for e in plan if e.driver_id == driver]
        assert len({tuple(e.driver[a] for a in DRAWN) for e in mine}) == 1
        assert all(e.case.scenario == roads[e.road] for e in mine)


def test_a_one_style_plan_names_a_driver_per_episode():
    plan = plan_episodes(str(DEFAULT_SCENARIO), "normal", 5, 1, (25.0, 70.0), 4)
    assert [e.driver_id for e in plan] == [f"4-{n}" for n in range(5)]


def test_generated_mixed_set_records_driver_and_true_style(tmp_path):
    out = tmp_path / "mixed.csv"
    spec = MixedSpec(("normal", "aggressive"), drivers=2, episodes=2, speeds_kmh=(40.0, 50.0), seed=7)
    generate_demos(spec, workers=0, out=out, command=["test"])
    table = DemoSet.load(out).episode_table()
    assert table.groupby("driver")["style"].nunique().eq(1).all()
    assert table.groupby("driver").size().tolist() == [2, 2, 2, 2]
    assert table["style"].value_counts().to_dict() == {"normal": 4, "aggressive": 4}


def test_a_set_without_the_driver_column_reads_as_one_driver(sets, tmp_path):
    path = tmp_path / "old.csv"
    sets["normal"].save(path)
    pd.read_csv(path).drop(columns="driver").to_csv(path, index=False)
    assert (DemoSet.load(path).rows["driver"] == "0").all()


@pytest.mark.parametrize("bad", ["", "has space", "x" * 33, "a,b"])
def test_a_bad_driver_id_is_refused_with_its_line(sets, tmp_path, bad):
    path = tmp_path / "bad.csv"
    sets["normal"].save(path)
    rows = pd.read_csv(path, dtype={"driver": str}, keep_default_na=False)
    rows.loc[rows["episode"] == rows["episode"].max(), "driver"] = bad
    rows.to_csv(path, index=False)
    with pytest.raises(DemoError, match=r"bad\.csv: line \d+, column driver: not a driver id"):
        DemoSet.load(path)


def test_driver_ids_round_trip_as_text(tmp_path, sets):
    demos = sets["normal"]
    first = demos.select(demos.episode_table()["episode"] == 0)
    trajectory = first.trajectories()[0]
    meta = demo_meta(Scenario.load(DEFAULT_SCENARIO), demos.step_length, ["test"])
    infos = [EpisodeInfo("human", "human", driver="007"), EpisodeInfo("human", "human", driver="ann")]
    DemoSet.from_trajectories([trajectory, trajectory], infos, meta).save(tmp_path / "own.csv")
    assert DemoSet.load(tmp_path / "own.csv").episode_table()["driver"].tolist() == ["007", "ann"]
    assert json.loads((tmp_path / "own.json").read_text())["episodes"] == 2


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--style", "normal", "--styles", "normal,aggressive"], "not both"),
        (["--drivers", "3"], "--drivers goes with --styles"),
        (["--styles", "normal,sporty"], "no style 'sporty'"),
        (["--styles", "normal,normal"], "distinct styles"),
        (["--styles", "normal,"], "expected NAME,NAME"),
    ],
)
def test_mixed_generate_refuses_bad_flags_in_one_line(tmp_path, flags, message):
    result = apprentice_here("demos", "generate", *flags, "--out", tmp_path / "d.csv")
    assert result.returncode == 2
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "d.csv").exists()


def test_mixed_generate_from_the_command_line(tmp_path):
    out = tmp_path / "mixed.csv"
    flags = ["--styles", "all", "--drivers", "1", "--episodes", "2", "--speeds", "40:50"]
    result = apprentice_here("demos", "generate", *flags, "--workers", "0", "--out", out)
    assert result.returncode == 0, result.stderr
    table = DemoSet.load(out).episode_table()
    assert sorted(table["style"].unique()) == sorted(STYLES) and table["driver"].nunique() == 3
