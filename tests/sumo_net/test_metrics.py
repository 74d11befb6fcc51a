"""`sumo_net.metrics` on hand-built episodes, every value worked out by hand, and its users agreeing."""

import math

import numpy as np
import pandas as pd
import pytest

from apprentice.evaluation.results import trajectory_metrics
from apprentice.round_trips import style_metrics
from sumo_net import STATE_FIELDS, Trajectory, metrics, success
from sumo_net.dynamics import G

LIMIT = 10.0
"""m/s, everywhere in these episodes."""


def episode(v, a=None, d_stop=None, outcome="stopped") -> Trajectory:
    """States 1 s apart under a 10 m/s limit (a and d_stop default to 0 and to 50 m … 2.5 m)."""
    v = np.asarray(v, dtype=float)
    n = len(v)
    a = np.zeros(n) if a is None else np.asarray(a, dtype=float)
    d_stop = np.linspace(50.0, 2.5, n) if d_stop is None else np.asarray(d_stop, dtype=float)
    limit = np.full(n, LIMIT)
    states = np.column_stack([np.arange(n, dtype=float), v, a, d_stop, limit, limit, np.full(n, 1e3)])
    return Trajectory(states, np.zeros(n - 1), outcome, float(d_stop[-1]))


# Above the limit for 2 s, at it from t = 2 s, 5 % over at t = 3 s, then braking to rest; one step at
# 5 m/s² (over 0.5 g = 4.905 m/s², under 0.55 g = 5.396 m/s²).
SPEEDS = [12.0, 11.0, 10.0, 10.5, 10.0, 10.0, 9.0, 8.0, 5.0, 2.0, 0.05]
ACCELERATIONS = [0.0, -1.0, -1.0, 0.5, -0.5, 0.0, -1.0, -1.0, -5.0, -3.0, -1.95]


@pytest.fixture
def braking() -> Trajectory:
    return episode(SPEEDS, ACCELERATIONS)


def test_settling_starts_at_the_first_state_at_or_below_the_limit(braking):
    assert metrics.settled_index(braking) == 2
    np.testing.assert_array_equal(metrics.settled(braking), [False, False] + [True] * 9)
    assert metrics.settle_time(braking) == 2.0
    assert metrics.settle_time(episode([10.0, 9.0])) == 0.0  # at the limit counts as settled


def test_speeding_once_settled(braking):
    assert metrics.peak_overspeed(braking) == pytest.approx(0.05)  # the 10.5 m/s at t = 3 s
    assert metrics.mean_overspeed(braking) == pytest.approx(0.05 / 9)  # 9 settled states
    assert metrics.time_over_limit_share(braking) == pytest.approx(3 / 10)  # steps from 12, 11, 10.5
    assert metrics.peak_overspeed(episode([9.0, 8.0, 0.0])) == 0.0


def test_a_car_that_never_settles_is_held_to_the_limit_after_its_grace():
    never = episode([13.0, 12.0, 11.5, 11.0, 10.5, 10.2, 10.2])
    assert metrics.settled_index(never) is None
    assert metrics.settled(never).tolist() == [False] * 5 + [True] * 2  # from t = 5 s on
    assert metrics.settle_time(never) == math.inf
    assert metrics.peak_overspeed(never) == pytest.approx(0.02)  # 10.2 m/s after 5 s, not 13 at t = 0
    assert success(never).overspeed == metrics.peak_overspeed(never)


def test_settling_late_is_held_to_the_limit_from_the_settle_time():
    """Down to the limit only at t = 6 s: the 11 m/s at t = 5 s, past the grace, counts."""
    late = episode([12.0, 12.0, 12.0, 12.0, 12.0, 11.0, 10.0, 10.1, 5.0])
    assert metrics.settle_time(late) == 6.0
    assert metrics.peak_overspeed(late) == pytest.approx(0.1)
    assert not success(late).speed_ok  # 6 s > SETTLE_TIME, though the overspeed is within 2 %


def test_cruise_ratio_is_the_settled_quantile(braking):
    """Settled ratios sorted: 0.005 0.2 0.5 0.8 0.9 1 1 1 1.05; the 0.9 quantile sits at 7.2 of 0 … 8,
    so 1 + 0.2 · 0.05 (over all 11 states it would be 1.1; no state lies 100 m from the line)."""
    assert metrics.cruise_ratio(braking) == pytest.approx(1.01)


def test_accelerations(braking):
    assert metrics.peak_braking(braking) == 5.0
    assert metrics.peak_abs_acceleration(braking) == 5.0
    assert metrics.peak_jerk(braking) == pytest.approx(4.0)  # −1 → −5 m/s² in 1 s
    assert metrics.time_over_half_g(braking) == 1.0  # the one step at 5 m/s²
    assert metrics.peak_braking(episode([5.0, 6.0], [0.0, 1.0])) == 0.0  # never braking
    edge = episode([10.0, 9.0, 8.0], [0.0, -0.499 * G, -0.501 * G])  # just under and just over 0.5 g
    assert metrics.time_over_half_g(edge) == 1.0


def test_one_state_has_no_steps():
    alone = episode([5.0])
    assert metrics.time_over_limit_share(alone) == 0.0
    assert metrics.peak_jerk(alone) == 0.0 and metrics.time_over_half_g(alone) == 0.0


def test_stop_distance_and_time_to_stop(braking):
    assert metrics.stop_distance(braking) == 2.5
    assert metrics.time_to_stop(braking) == 10.0
    ran = episode([10.0, 10.0, 10.0], d_stop=[15.0, 5.0, -5.0], outcome="ran_stop")
    assert metrics.stop_distance(ran) == -5.0 and math.isnan(metrics.time_to_stop(ran))


def test_success_is_made_of_the_metrics(braking):
    verdict = success(braking)
    assert verdict.settle_time == 2.0 and verdict.overspeed == pytest.approx(0.05)
    assert verdict.stop_distance == 2.5 and verdict.peak_abs_acceleration == 5.0
    assert verdict.stopped_in_window and verdict.comfort_ok and not verdict.speed_ok  # 5 % > 2 %


def test_a_table_of_columns_measures_like_the_trajectory(braking):
    rows = pd.DataFrame(braking.states, columns=list(STATE_FIELDS))
    for name in ("settle_time", "peak_overspeed", "cruise_ratio", "peak_jerk", "time_over_half_g"):
        assert getattr(metrics, name)(rows) == getattr(metrics, name)(braking), name
    assert success(rows, "stopped") == success(braking)


def test_one_set_of_style_metrics_for_the_evaluation_and_the_round_trip(braking):
    values = metrics.style_values(braking)
    assert list(values) == list(metrics.STYLE_METRICS)
    assert values == {
        "cruise_ratio": pytest.approx(1.01),
        "peak_braking_ms2": 5.0,
        "stop_distance_m": 2.5,
        "time_to_stop_s": 10.0,
    }
    evaluation = trajectory_metrics(braking, None)
    assert {name: evaluation[name] for name in values} == values
    ran = episode([10.0, 10.0, 10.0], d_stop=[15.0, 5.0, -5.0], outcome="ran_stop")
    means = style_metrics([braking, ran])
    assert means["cruise_ratio"] == pytest.approx((1.01 + 1.0) / 2)
    assert means["stop_distance_m"] == pytest.approx((2.5 - 5.0) / 2)
    assert means["time_to_stop_s"] == 10.0  # the episode that ran the stop has none
