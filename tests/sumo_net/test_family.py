"""Road families: the spec's checks, deterministic sampling, the road cache, the env on several roads."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sumo_net import StopSignEnv
from sumo_net.errors import InputError
from sumo_net.family import FamilySpec
from sumo_net.road_cache import LAYOUT_FILE, cached_roads, layout_key
from sumo_net.scenario import Scenario
from tests.conftest import ROOT
from tests.helpers import BAD_SPECS

EXAMPLE = ROOT / "configs" / "families" / "train.toml"


def test_the_example_family_has_drops_rises_and_both_stop_types():
    roads = FamilySpec.load(EXAMPLE).sample(50, seed=0)
    assert {r.parameters["stop_type"] for r in roads} == {"priority_stop", "allway_stop"}
    steps = [np.diff([kmh for _, kmh in r.parameters["limits"]]) for r in roads]
    assert any((s < 0).any() for s in steps) and any((s > 0).any() for s in steps)
    masses = [r.layout.vehicle.mass for r in roads]
    assert 1300 <= min(masses) < max(masses) <= 1700


def test_draws_stay_in_their_ranges_and_choices(small_family):
    for road in FamilySpec.load(small_family).sample(200, seed=5):
        p = road.parameters
        assert 120 <= p["approach_m"] <= 160 and p["after_m"] == 40
        assert p["approach_m"] == round(p["approach_m"], 2)
        if p["profile"] == "drop":
            (start, first), (at, second) = p["limits"]
            assert (start, first) == (0.0, 60) and 50 <= at <= 90 and second in (30, 40)
        else:
            assert p["limits"] == [[0.0, 50]]
        assert road.layout.limits[-1][1] == pytest.approx(p["limits"][-1][1] / 3.6)


def test_sampling_is_deterministic_and_road_i_does_not_depend_on_n(small_family):
    spec = FamilySpec.load(small_family)
    five = [r.parameters for r in spec.sample(5, seed=3)]
    assert five == [r.parameters for r in spec.sample(5, seed=3)]
    assert five[:2] == [r.parameters for r in spec.sample(2, seed=3)]
    assert five != [r.parameters for r in spec.sample(5, seed=4)]


@pytest.mark.parametrize("case", sorted(BAD_SPECS))
def test_a_bad_spec_is_one_line_naming_the_file_and_the_key(tmp_path, case):
    text, expected = BAD_SPECS[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError) as error:
        FamilySpec.load(path)
    message = str(error.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    assert expected in message


@pytest.fixture(scope="module")
def two_roads(small_family, tmp_path_factory):
    """Two built roads of the small family (a drop and a flat one), and the cache holding them."""
    cache = tmp_path_factory.mktemp("road-cache")
    roads = FamilySpec.load(small_family).sample(12, seed=0)
    drop = next(r for r in roads if r.parameters["profile"] == "drop")
    flat = next(r for r in roads if r.parameters["profile"] == "flat")
    return cached_roads(cache, [drop.layout, flat.layout], workers=2), (drop, flat), cache


def test_a_cached_road_is_where_its_key_says_and_is_built_as_drawn(two_roads):
    folders, roads, cache = two_roads
    for folder, road in zip(folders, roads, strict=True):
        assert folder == cache / layout_key(road.layout) and (folder / LAYOUT_FILE).is_file()
        scenario = Scenario.load(folder)
        assert scenario.stop.position == pytest.approx(road.parameters["approach_m"], abs=0.01)
        assert scenario.stop.junction_type == road.parameters["stop_type"]
        assert scenario.vehicle.mass == road.layout.vehicle.mass
    drop = Scenario.load(folders[0])
    assert drop.limit_changes[0][0] == pytest.approx(roads[0].parameters["limits"][1][0], abs=0.01)


def test_a_damaged_cache_entry_is_rebuilt_and_the_others_are_kept(two_roads):
    folders, roads, cache = two_roads
    edges = folders[0] / "road.edg.xml"
    original = edges.read_text()
    kept = (folders[1] / "road.net.xml").stat().st_mtime_ns
    edges.write_text(original.replace('speed="', 'speed="1'))  # the net is now stale
    (cache / ".0123.killed-build.partial").mkdir()  # what a killed build leaves
    again = cached_roads(cache, [r.layout for r in roads])
    assert again == folders and edges.read_text() == original
    assert (folders[1] / "road.net.xml").stat().st_mtime_ns == kept
    assert sorted(p.name for p in cache.iterdir()) == sorted([".lock", *(f.name for f in folders)])


def test_the_env_drives_several_roads_and_reports_each_episodes_road(two_roads):
    folders, _, _ = two_roads
    scenarios = [Scenario.load(f) for f in folders]
    env = StopSignEnv(folders)
    try:
        drawn = [env.reset(seed=seed)[1]["road"] for seed in range(12)]
        assert set(drawn) == {0, 1}
        assert drawn == [env.reset(seed=seed)[1]["road"] for seed in range(12)]
        for road in (1, 0, 0):
            obs, info = env.reset(seed=1, options={"road": road})
            assert info["road"] == road and env.scenario == scenarios[road]
            assert obs[2] == pytest.approx(scenarios[road].stop.position, abs=0.01)  # d_stop at start
            assert env.dynamics.params == scenarios[road].vehicle
        with pytest.raises(InputError, match="not one of the env's 2 roads"):
            env.reset(options={"road": 2})
        _, info = env.reset(seed=0, options={"scenario": folders[1]})  # back to one road
        assert env.roads == (scenarios[1],) and info["road"] == 0
    finally:
        env.close()


def test_one_road_in_a_list_drives_as_the_road_alone(two_roads):
    folders, _, _ = two_roads
    episodes = []
    for scenario in (folders[0], [folders[0]]):
        env = StopSignEnv(scenario)
        try:
            obs, _ = env.reset(seed=4, options={"initial_speed": 12.0})
            rows = [obs]
            for _ in range(30):
                rows.append(env.step(np.array([0.3], dtype=np.float32))[0])
            episodes.append(np.array(rows))
        finally:
            env.close()
    assert np.array_equal(episodes[0], episodes[1]) and not math.isnan(episodes[0].sum())


@pytest.mark.slow
def test_every_road_of_the_example_family_builds_where_it_was_drawn(tmp_path):
    roads = FamilySpec.load(EXAMPLE).sample(50, seed=0)
    folders = cached_roads(tmp_path, [r.layout for r in roads], workers=2)
    for folder, road in zip(folders, roads, strict=True):
        scenario = Scenario.load(folder)
        assert scenario.stop.position == pytest.approx(road.layout.approach, abs=0.01)
        assert scenario.stop.junction_type == road.layout.stop_type
        limits = road.layout.limits
        pairs = zip(limits[1:], limits[:-1], strict=True)
        wanted = [(p, v) for (p, v), (_, before) in pairs if abs(v - before) > 1e-9]
        assert len(scenario.limit_changes) == len(wanted)
        for (at, speed), (p, v) in zip(scenario.limit_changes, wanted, strict=True):
            assert at == pytest.approx(p, abs=0.01) and speed == pytest.approx(v, abs=1e-3)
