"""Fair starts (`sumo_net.trajectory.fair_start`) and the batch grids that use them: road families and
the run's own roads (configs/batches/family.toml)."""

from __future__ import annotations

import math

import pytest

from apprentice.evaluation.batch import load_batch, on_run_roads
from apprentice.evaluation.resolve import reference_driver, style_preset
from irl.demos.sumo_drivers import ExpertEpisode, run_expert_episode
from sumo_net import DEFAULT_SCENARIO, Scenario
from sumo_net.errors import InputError
from sumo_net.family import FamilySpec
from sumo_net.ranges import KMH
from sumo_net.rollout import Case
from sumo_net.trajectory import (
    REACH_DECELERATION,
    START_REACH,
    fair_start,
    fair_start_on,
    success,
)
from tests.conftest import ROOT

FAMILY_GRID = """
[[grid]]
family = "unseen"
speeds_kmh = [30, 60, 90, 100]
road_family = "{family}"
roads = 3
road_seed = 4
"""


def test_a_start_is_capped_at_its_reach_of_the_first_limit():
    limits = [(0.0, 50 * KMH)]
    assert fair_start(40 * KMH, limits) == pytest.approx(40 * KMH)
    assert fair_start(90 * KMH, limits) == pytest.approx(START_REACH * 50 * KMH)


def test_a_start_leaves_the_road_to_brake_for_a_lower_limit_ahead():
    """From the fair start, braking at REACH_DECELERATION reaches 30 km/h exactly at the change."""
    limits = [(0.0, 60 * KMH), (40.0, 30 * KMH), (200.0, 50 * KMH)]
    v0 = fair_start(90 * KMH, limits)
    assert v0 < START_REACH * 60 * KMH
    assert v0**2 - 2 * REACH_DECELERATION * 40.0 == pytest.approx((30 * KMH) ** 2)


def _sumo(env, scenario: Scenario, v0: float):
    driver = reference_driver(scenario, style_preset(scenario, "normal"))
    return run_expert_episode(env, ExpertEpisode(Case(v0, 0, str(scenario.folder)), "normal", driver))


def test_sumos_driver_fails_from_far_above_the_limit_and_passes_from_the_fair_start(
    env, limit_drop_scenario
):
    """bench/success_rule.md's finding on one road: from 90 km/h on a 60 km/h road SUMO's IDM brakes
    past 0.55 g; from the fair start (78 km/h) it passes."""
    raw = success(_sumo(env, limit_drop_scenario, 90 * KMH))
    assert not raw.comfort_ok
    start = fair_start_on(90 * KMH, limit_drop_scenario)
    assert start == pytest.approx(START_REACH * 60 * KMH, rel=1e-3)
    assert success(_sumo(env, limit_drop_scenario, start)).success


def test_a_family_grid_draws_its_roads_with_their_own_cars_and_fair_starts(tmp_path, small_family):
    batch_file = tmp_path / "family.toml"
    batch_file.write_text(FAMILY_GRID.format(family=small_family))
    cases = load_batch(batch_file).cases
    roads = FamilySpec.load(small_family).sample(3, 4)
    assert {case.layout for case in cases} == {road.layout for road in roads}
    for road in roads:
        mine = [case for case in cases if case.layout == road.layout]
        starts = [case.initial_speed for case in mine]
        assert starts == sorted(set(starts))  # starts that meet at the cap are one case
        assert max(starts) == pytest.approx(fair_start(100 * KMH, road.layout.limits))
        assert math.isclose(mine[0].approach, road.layout.approach)
    assert cases[0].case_id == "unseen-small00-v30"


def test_the_shipped_family_batch_has_the_runs_roads_and_twelve_unseen_roads():
    batch = load_batch(ROOT / "configs/batches/family.toml")
    assert len({case.layout for case in batch.cases}) == 12
    assert {case.family for case in batch.cases} == {"unseen"}
    assert all(case.layout.limits[0][1] * START_REACH >= case.initial_speed for case in batch.cases)
    ((family, speeds),) = batch.run_grids
    widened = on_run_roads(batch, [str(DEFAULT_SCENARIO)])
    seen = [case for case in widened.cases if case.family == family]
    assert [case.case_id for case in seen][-1] == "seen-road0-v78"  # 80 and 90 meet at 1.3 × 60
    assert len(seen) == len(speeds) - 1 and widened.cases[len(seen) :] == batch.cases


@pytest.mark.parametrize(
    ("grid", "problem"),
    [
        ("run_roads = 1", "run_roads must be true"),
        ("run_roads = true\napproach_m = [100]", "give run_roads or approach_m, not both"),
        ('road_family = "{family}"\napproach_m = [100]', "give road_family or approach_m, not both"),
        ('road_family = "nowhere.toml"', "nowhere.toml"),
        ('road_family = "{family}"\nroads = 0', "roads: must be an integer in"),
        ("roads = 3\napproach_m = [100]", "roads need road_family"),
        ('road_family = "{family}"\nscenario = "."', "give scenario or road_family, not both"),
    ],
)
def test_a_bad_family_or_run_roads_grid_is_one_error(tmp_path, small_family, grid, problem):
    path = tmp_path / "bad.toml"
    path.write_text(f'[[grid]]\nfamily = "x"\nspeeds_kmh = [30]\n{grid.format(family=small_family)}\n')
    with pytest.raises(InputError, match=problem):
        load_batch(path)


class _Braking:
    """A stand-in expert for the stop check: its greedy policy brakes gently throughout."""

    def greedy(self):
        return _brake


def _brake(obs, rng) -> float:
    return -0.2


def test_the_expert_stop_check_drives_fair_starts(limit_drop_scenario):
    from irl.expert_fit import stop_check
    from sumo_net import RolloutPool

    with RolloutPool(workers=0) as pool:
        table = stop_check(_Braking(), pool, str(limit_drop_scenario.folder), speeds_kmh=(30.0, 90.0))
    assert list(table["start_kmh"]) == [30.0, pytest.approx(78.0, abs=0.1)]
