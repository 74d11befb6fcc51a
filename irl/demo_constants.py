"""The demonstrator's own reward constants, measured from its good demonstrations.

`RewardConfig`'s b_c, d* and the cruise share k are the demonstrator's parameters, not the map's: the
defaults are SUMO's normal driver (b_c = 2.5 m/s², d* = 2 m, k = 1), and GIRL cannot recover them
(its residual over b_c is flat, bench/reward_residual.md). `[girl] constants = "demos"` measures them
instead, each over the good episodes that ended `stopped`, from a metric the evaluation already
computes (`sumo_net.metrics`, docs/reward.md#the-demonstrators-constants):

    b_c = median_e peak_braking(e)     (m/s², the largest deceleration of each episode)
    d*  = mean_e stop_distance(e)      (m, d_stop at rest)
    k   = median_e cruise_ratio(e)     (1, the 0.9 quantile of v / v_lim once settled)

and, with b_c, the approach's time headway (`stop_headway`, `RewardConfig.stop_headway`):

    τ = median_e median_k τ_k,   τ_k = (2 b_c x_k + v_r² − v_k²) / (2 b_c (v_k − v_r))   (s)

over the steps k of each episode's last braking (x_k = d_stop − d_stop at rest, v_k > 2 v_r): the τ
whose headway curve v_h passes through (x_k, v_k) (`irl.reward_terms.headway_speed` solved for τ).

b_c and k are medians: their spreads are skewed, and one episode far from the driver's plan moves the
mean, not the median (the conservative set of bench/reward_test_roads.py, seed 0: peak braking median
1.82 m/s², mean 2.00, one good episode at 8.5; b_c's skew +3.7 to +6.6, bench/reward_test_roads.md,
"Why the mean"). d* is the mean: the rests are symmetric and flat (skew within ±0.2, sd w/√12 of
SUMO's uniform gap draw of width w), where the mean estimates the same centre as the median with 1/√3
of its standard error (0.040 against 0.068 m for 120 rests 1.5 m wide). The other constants (σ's, g,
v*, p) keep their defaults.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from irl.reward_config import DEFAULT_REWARD_CONFIG, RewardConfig
from sumo_net.env import REST_SPEED
from sumo_net.errors import InputError
from sumo_net.metrics import column, cruise_ratio, peak_braking, stop_distance

if TYPE_CHECKING:
    import pandas as pd

    from irl.demos.dataset import DemoSet
    from sumo_net.trajectory import Trajectory

CONSTANTS = ("fixed", "demos")
"""`[girl] constants`: `fixed`, `RewardConfig`'s defaults (the normal driver's); `demos`, b_c, d* and k
measured from the demonstrations (`measured_constants`)."""
MEASURED = ("comfortable_decel", "d_star", "cruise_share")
"""The `RewardConfig` fields `constants = "demos"` measures (b_c m/s², d* m, k 1), in the column order
of `episode_constants`."""


def measured_constants(
    episodes: Sequence[Trajectory], base: RewardConfig = DEFAULT_REWARD_CONFIG
) -> RewardConfig:
    """`base` with b_c, d* and the cruise share k measured over `episodes` (stopped ones,
    `constants_of`): their peak braking (m/s²), stop distance (m) and cruise/limit; `InputError`
    without an episode."""
    if not episodes:
        raise InputError("constants = demos: no good stopped episode to measure the constants from")
    config = constants_of(episode_constants(episodes), base=base)
    tau = np.median([stop_headway(e, config.comfortable_decel) for e in episodes])
    return replace(config, stop_headway=max(0.0, float(tau)))


def stop_headway(episode: Trajectory, b_c: float) -> float:
    """τ (s) of one stopped episode: the median over its approach's steps (`approach`) of the τ_k whose
    headway curve at b_c (m/s²) passes through the step (module docstring); 0 without a step."""
    x, v = approach(episode, b_c)  # (K,) m, m/s
    if not x.size:
        return 0.0
    tau = (2.0 * b_c * x + REST_SPEED**2 - v * v) / (2.0 * b_c * (v - REST_SPEED))
    return float(np.median(tau))


def approach(episode: Trajectory, b_c: float) -> tuple[np.ndarray, np.ndarray]:
    """(K,) x (m before the rest) and (K,) v (m/s) of the steps of an episode's approach to the stop:
    its last braking (a < 0 up to rest) from the last onset of a braking ≥ b_c / 2 (m/s²), v > 2 v_r.
    The last onset, not the first: a start above the limit brakes to it at once, and an IDM driver may
    then ease off the speed without a ≥ 0 all the way to the stop (with the first onset, 5 of normal
    seed 0's 9 good episodes on its one-limit 60 km/h road measured τ = 5.2–5.7 s)."""
    d, v, a = (column(episode, name) for name in ("d_stop", "v", "a"))
    braking = np.flatnonzero(a >= 0.0)
    start = braking[-1] + 1 if braking.size else 0  # the first step of the last braking
    firm = -a[start:] >= 0.5 * b_c
    onsets = np.flatnonzero(firm & ~np.r_[False, firm[:-1]])
    start += onsets[-1] if onsets.size else 0  # from its last onset of braking at b_c / 2 or more
    x, v = d[start:] - d[-1], v[start:]
    keep = v > 2.0 * REST_SPEED
    return x[keep], v[keep]


def episode_constants(episodes: Sequence[Trajectory]) -> np.ndarray:
    """(E, 3) each episode's peak braking (m/s²), stop distance (m) and cruise/limit: the values b_c, d*
    and k are measured on (`constants_of`)."""
    return np.array([(peak_braking(e), stop_distance(e), cruise_ratio(e)) for e in episodes])


def constants_of(
    values: np.ndarray, weights: np.ndarray | None = None, base: RewardConfig = DEFAULT_REWARD_CONFIG
) -> RewardConfig:
    """`base` with b_c and k the medians and d* the mean of `values` (E, 3) (`episode_constants`; module
    docstring), each episode weighted by `weights` (E,) ≥ 0 when given (the weighted median, the
    smallest value whose cumulative weight reaches half the total, and the weighted mean; multi-intent
    GIRL weights by responsibility, `irl.multi_intent_constants`)."""
    skewed = values[:, [0, 2]]  # (E, 2): b_c's and k's columns, measured by their medians
    if weights is None or not np.sum(weights) > 0.0:  # no weight left (every z underflowed): unweighted
        b_c, k = np.median(skewed, axis=0)
        d_star = values[:, 1].mean()
    else:
        order = np.argsort(skewed, axis=0)  # (E, 2)
        cumulative = np.cumsum(np.asarray(weights, dtype=float)[order], axis=0)
        at = np.argmax(cumulative >= 0.5 * cumulative[-1], axis=0)  # (2,)
        b_c, k = skewed[order[at, [0, 1]], [0, 1]]
        d_star = np.average(values[:, 1], weights=weights)
    return replace(base, **dict(zip(MEASURED, map(float, (b_c, d_star, k)), strict=True)))


def measured_on(table: pd.DataFrame) -> pd.Series:
    """(E,) bool: the episodes of a `DemoSet.episode_table` the constants are measured on, the good
    ones that ended `stopped` (a bad or unfinished episode is no sample of the driver's plan)."""
    return (table["label"] == "good") & (table["outcome"] == "stopped")


def demo_constants(demos: DemoSet, constants: str = "fixed") -> RewardConfig:
    """The reward constants for `constants` (one of `CONSTANTS`): the defaults, or measured on the
    good demonstrations that ended `stopped` (`measured_constants`)."""
    if constants not in CONSTANTS:
        raise InputError(f"constants must be one of {', '.join(CONSTANTS)}, got {constants!r}")
    if constants == "fixed":
        return DEFAULT_REWARD_CONFIG
    return measured_constants(good_stopped(demos))


def good_stopped(demos: DemoSet) -> list[Trajectory]:
    """The good demonstrations that ended `stopped` (`measured_on`): the episodes every constant is
    measured on."""
    good = demos.select(measured_on(demos.episode_table()))
    return good.trajectories() if good.n_episodes else []
