"""The planner: the exact optimum of a reward on one road, checked against real SUMO episodes."""

from __future__ import annotations

import numpy as np
import pytest

from agent.planner import PlannerGrid, grid_lookup, plan, road_limits
from irl.reward import Reward
from sumo_net import Case, RolloutPool, success
from sumo_net.env import DEFAULT_SCENARIO
from sumo_net.scenario import Scenario

GAMMA = 0.995
COARSE = PlannerGrid(d_step=2.0, v_step=0.5)
"""A grid 4× coarser than the default, to keep the test fast."""
REWARD = Reward(np.array([0.1, 0.01, 0.89]), "smooth")


@pytest.fixture(scope="module")
def planned():
    return plan(REWARD, GAMMA, Scenario.load(DEFAULT_SCENARIO), COARSE)


@pytest.fixture(scope="module")
def episodes(planned):
    with RolloutPool(workers=0) as pool:
        cases = [Case(kmh / 3.6, seed=i) for i, kmh in enumerate((30, 60))]
        return pool.run(planned, cases), pool.run(_constant_brake, cases)


def _constant_brake(obs: np.ndarray, rng: np.random.Generator) -> float:
    """Cruise, then the constant brake that stops 2 m before the line (a hand-made driver)."""
    v, d_stop = float(obs[0]), float(obs[2])
    needed = v * v / (2.0 * max(d_stop - 2.0, 0.1))
    return 0.09 if needed < 1.5 else -min(needed / 9.81, 1.0)


def test_the_planned_driver_stops_and_beats_a_hand_made_one(episodes):
    planned, hand_made = episodes
    for mine, theirs in zip(planned, hand_made, strict=True):
        assert mine.outcome == "stopped" and success(mine).success
        assert REWARD.discounted_return(mine, GAMMA) > REWARD.discounted_return(theirs, GAMMA)


def test_the_planned_value_is_the_return_sumo_gives(planned, episodes):
    """H at the start plus ωᵀϕ(s_0) is the planner's value; the real episode's return must match it
    (the dynamics model is SUMO's Euler step), up to the grid's resolution."""
    for trajectory in episodes[0]:
        v0, d0 = trajectory.states[0, 1], trajectory.states[0, 3]
        lookup = grid_lookup(np.array([d0]), np.array([v0]), planned.h.shape, COARSE, planned.origin)
        predicted = float((planned.h.ravel()[lookup.index] * lookup.weight).sum())
        predicted += float(REWARD.rewards(trajectory, GAMMA)[0])
        actual = REWARD.discounted_return(trajectory, GAMMA)
        assert predicted == pytest.approx(actual, rel=0.02, abs=0.05)


def test_road_limits_follow_the_scenario():
    scenario = Scenario.load(DEFAULT_SCENARIO)
    d = np.array([0.0, 100.0, scenario.stop.position])
    expected = [scenario.limit_at(scenario.stop.position - x) for x in d]
    np.testing.assert_allclose(road_limits(scenario, d)["v_lim"], expected)


ANTICIPATING = Reward(np.array([0.1, 0.2, 0.5, 0.2]), ("stop", "progress", "comfort", "anticipation"))
"""A reward with a term that reads the next limit and the distance to it."""


def test_the_planner_reads_the_next_limit_as_the_env_reports_it(limit_drop_scenario):
    """On a road with a drop, the planner's limit columns are the env's, and its value under a term
    that reads v_lim_next and d_lim_next is the return SUMO gives (a wrong next limit would move it)."""
    planned = plan(ANTICIPATING, GAMMA, limit_drop_scenario, COARSE)
    with RolloutPool(workers=1) as pool:
        (trajectory,) = pool.run(planned, [Case(60 / 3.6, seed=0, scenario=limit_drop_scenario.folder)])
    limits = road_limits(limit_drop_scenario, trajectory["d_stop"])
    for name, column in limits.items():
        np.testing.assert_allclose(column, trajectory[name], atol=1e-6)
    assert trajectory["v_lim_next"][0] < trajectory["v_lim"][0]  # the drop is ahead at the start
    v0, d0 = trajectory.states[0, 1], trajectory.states[0, 3]
    lookup = grid_lookup(np.array([d0]), np.array([v0]), planned.h.shape, COARSE, planned.origin)
    predicted = float((planned.h.ravel()[lookup.index] * lookup.weight).sum())
    predicted += float(ANTICIPATING.rewards(trajectory, GAMMA)[0])
    actual = ANTICIPATING.discounted_return(trajectory, GAMMA)
    assert predicted == pytest.approx(actual, rel=0.02, abs=0.05)
    assert trajectory.outcome == "stopped"


HEADWAY_TERMS = ("stop_linear", "comfort_over_b_c_linear", "stop_headway_linear")
"""The stop, the style's braking cost and the approach's headway hinge
(docs/reward.md#the-approachs-headway)."""


def test_the_optimum_under_the_headway_hinge_rides_its_curve():
    """With `stop_headway_linear` (w = 2, as bench/reward_test_roads.md's) the optimum approaches near
    the headway curve v_h, braking softly in the last metres, so it comes to rest later than under the
    braking cost alone, which brakes at one level b_c (the default grid: the coarse one cannot resolve
    the last metres)."""
    from irl.reward_terms import State, headway_speed
    from sumo_net.metrics import column, time_to_stop

    scenario = Scenario.load(DEFAULT_SCENARIO)
    weights = {"with": np.array([1.0, 40.0, 2.0]), "without": np.array([1.0, 40.0, 0.0])}
    cases = [Case(kmh / 3.6, seed=i) for i, kmh in enumerate((30, 60))]
    with RolloutPool(workers=0) as pool:
        runs = {k: pool.run(plan(Reward(w, HEADWAY_TERMS), GAMMA, scenario), cases)
                for k, w in weights.items()}  # fmt: skip
    config = Reward(weights["with"], HEADWAY_TERMS).config

    def over(trajectory) -> float:
        """The largest v − v_h (m/s) more than 1 m before d*."""
        d, v = column(trajectory, "d_stop"), column(trajectory, "v")
        return float(np.max((v - headway_speed(State(v=v, d_stop=d), config))[d > config.d_star + 1.0]))

    for mine, theirs in zip(runs["with"], runs["without"], strict=True):
        assert mine.outcome == theirs.outcome == "stopped"
        assert over(mine) < min(1.0, over(theirs) - 0.4)  # m/s
        assert time_to_stop(mine) > time_to_stop(theirs) + 1.0  # s


def test_the_grid_puts_a_node_on_d_star_so_the_optimum_rests_there():
    """d* = 2.4 m lies inside a 1 m cell: bilinear interpolation cuts `stop_linear`'s kink there and
    the optimum comes to rest short of d* (2.66 m); with a node on d* (`PlannerGrid.anchor`) at d*."""
    from dataclasses import replace

    from irl.reward_config import DEFAULT_REWARD_CONFIG

    config = replace(DEFAULT_REWARD_CONFIG, d_star=2.4)
    reward = Reward(np.array([1.0, 40.0]), ("stop_linear", "comfort_over_b_c_linear"), config)
    scenario = Scenario.load(DEFAULT_SCENARIO)
    assert PlannerGrid().origin(2.4) == pytest.approx(0.4)
    assert PlannerGrid(anchor=False).origin(2.4) == PlannerGrid().origin(2.0) == 0.0
    rest = {}
    with RolloutPool(workers=0) as pool:
        for anchor in (True, False):
            policy = plan(reward, GAMMA, scenario, PlannerGrid(anchor=anchor))
            (trajectory,) = pool.run(policy, [Case(50 / 3.6, seed=0)])
            rest[anchor] = trajectory.d_final
    assert rest[True] == pytest.approx(2.4, abs=0.05)
    assert rest[False] > 2.4 + 0.15  # the cut kink: 2.66 m
