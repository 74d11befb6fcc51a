"""Policy features φ(s): the 9 inputs of the linear expert policy and of the RL policies.

The paper builds 9 features from the state without listing them (section IV-B). Ours include the terms
of SUMO's IDM acceleration, so that the linear policy class can represent the SUMO expert (a
feasibility run without them could not pull away from low speeds or stopped far short):

    a_IDM = a_max [1 − (v/v0)^δ − (s*/s)²],   s* = s0 + v T + v Δv / (2 √(a_max b))

with the stop line as a standing obstacle (gap s = d_stop, closing speed Δv = v). They read the road
ahead as SUMO's IDM does (its `freeSpeed` for an upcoming lane): above the next limit, the place where
it starts is a standing obstacle too (s = d_lim_next, Δv = v), and within the IDM gap of the next limit
that limit is the desired speed v0. SUMO drives by the smaller of the two accelerations; the free-road
term fades by exp(−limit term), so that their sum follows that minimum. The pedal is a share of the drive
force, which the engine's power caps at P/v above the power speed v_p = P / F_max, so the free-road
term is scaled by max(v, v_p)/v_p, and holding a speed against drag ∝ v² at power ∝ v³ takes a pedal
that grows with v³: without these two a linear policy cannot tell cruising at 80 km/h from 50 km/h (a
hand-drawn road with both fit R² 0.58; bench/policy_features_roads.md).

Each feature is dimensionless and bounded on the states the car visits, so θ is well scaled.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

import numpy as np

from sumo_net.dynamics import G

NAMES = (
    "bias",
    "drag",
    "idm_free_ahead",
    "idm_stop",
    "stop_deceleration",
    "stop_proximity",
    "overspeed_ahead",
    "idm_limit",
    "standstill",
)
"""The 9 policy features, in order; each is defined in one line in `_features`."""
LEAST_GAP = 0.1
"""Least distance (m) to the stop line or the next limit in the IDM gap ratios (s*/s)²: s = 0 at the
line would divide by 0."""


@dataclass(frozen=True)
class PolicyFeatureConfig:
    """Constants of the policy features (SI units), the IDM ones set to the `normal` style's preset."""

    s0: float = 2.0
    """IDM standstill gap to the stop line (m)."""
    headway: float = 1.2
    """IDM time headway T (s)."""
    comfort: float = 2.1
    """IDM √(a_max b) (m/s²): the geometric mean of its acceleration and comfortable deceleration."""
    gap_ratio_cap: float = 10.0
    """Cap of the IDM stop and limit terms (s*/s)², which grow without bound at the line."""
    deceleration_cap: float = 2.0
    """Cap of the kinematic stop deceleration (in g)."""
    distance_scale: float = 100.0
    """Length scale (m) of the proximity terms."""
    power_speed: float = 60000.0 / 5500.0
    """v_p (m/s): above it the drive force is power-limited, P / v (the shipped car: 60 kW / 5500 N)."""
    speed_scale: float = 20.0
    """Speed scale (m/s) of the drag term (v / speed_scale)³."""
    standstill_speed: float = 2.0
    """Speed scale (m/s) of the standstill term."""

    @staticmethod
    def from_dict(values: dict[str, Any]) -> PolicyFeatureConfig:
        known = {f.name for f in fields(PolicyFeatureConfig)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown policy feature constant(s): {', '.join(sorted(unknown))}")
        return PolicyFeatureConfig(**{k: float(v) for k, v in values.items()})

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


DEFAULT_POLICY_FEATURES = PolicyFeatureConfig()


def _desired_gap(v, config: PolicyFeatureConfig):
    """IDM's desired gap s* (m) to a standing obstacle at speed v (m/s): s0 + v T + v² / (2 √(a b))."""
    return config.s0 + v * config.headway + v * v / (2.0 * config.comfort)


def _features(
    v,
    a,
    d_stop,
    v_lim,
    v_lim_next,
    d_lim_next,
    config: PolicyFeatureConfig,
    minimum,
    maximum,
    exp,
    where,
    power=operator.pow,
):
    """The 9 features as a list, for floats (math) or arrays (numpy): one formula for both."""
    near_next = (d_lim_next < _desired_gap(v_lim_next, config)) & (v_lim_next < v_lim)
    v0 = where(near_next, v_lim_next, v_lim)  # the desired speed, reading the road ahead
    ratio = v / v0
    above_next = (v > v_lim_next) & (v_lim_next < v_lim)  # above a lower limit ahead
    limit_gap = maximum(d_lim_next, LEAST_GAP)
    limit_term = where(
        above_next, minimum(power(_desired_gap(v, config) / limit_gap, 2), config.gap_ratio_cap), 0.0
    )
    drive = maximum(v, config.power_speed) / config.power_speed
    stop_room = maximum(d_stop - config.s0, 0.5)
    return [
        1.0 + 0.0 * v,  # bias
        power(v / config.speed_scale, 3),  # drag: the pedal that holds v grows with v³
        (1.0 - power(minimum(ratio, 1.0), 4)) * drive * exp(-limit_term),  # IDM free 1 − (v/v0)^δ, δ = 4
        minimum(
            power(_desired_gap(v, config) / maximum(d_stop, LEAST_GAP), 2), config.gap_ratio_cap
        ),  # (s*/s)²
        minimum(v * v / (2.0 * stop_room) / G, config.deceleration_cap),  # v²/(2(d − s0)), in g
        exp(-d_stop / config.distance_scale),  # how near the stop line is
        maximum(ratio - 1.0, 0.0),  # overspeed share: above the desired speed v0
        limit_term,  # IDM term (s*/s)² with the next limit's start as the obstacle, while above it
        exp(-v / config.standstill_speed),  # ≈ 1 near standstill: hold or creep
    ]


def policy_features(
    v: np.ndarray,
    a: np.ndarray,
    d_stop: np.ndarray,
    v_lim: np.ndarray,
    v_lim_next: np.ndarray,
    d_lim_next: np.ndarray,
    config: PolicyFeatureConfig = DEFAULT_POLICY_FEATURES,
) -> np.ndarray:
    """φ(s) for n states given as arrays (n,) of the named fields (SI units) → (n, 9)."""
    arrays = np.broadcast_arrays(
        *(np.asarray(x, dtype=np.float64) for x in (v, a, d_stop, v_lim, v_lim_next, d_lim_next))
    )
    return np.stack(_features(*arrays, config, np.minimum, np.maximum, np.exp, np.where), axis=-1)


def features_from_observations(
    obs: np.ndarray, config: PolicyFeatureConfig = DEFAULT_POLICY_FEATURES
) -> np.ndarray:
    """φ(s) from env observations (n, 6) in `sumo_net.OBS_FIELDS` order → (n, 9)."""
    obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    return policy_features(*(obs[:, i] for i in range(6)), config=config)


def features_from_rows(rows, config: PolicyFeatureConfig = DEFAULT_POLICY_FEATURES) -> np.ndarray:
    """φ(s) from a table or mapping with the named state columns (e.g. demonstration rows) → (n, 9)."""
    names = ("v", "a", "d_stop", "v_lim", "v_lim_next", "d_lim_next")
    return policy_features(*(np.asarray(rows[n], dtype=np.float64) for n in names), config=config)


def single_state_features(obs, config: PolicyFeatureConfig = DEFAULT_POLICY_FEATURES) -> list[float]:
    """φ(s) of one observation in plain floats: the rollout hot loop (numpy on 9 numbers is slower)."""
    return _features(*(float(x) for x in obs[:6]), config, min, max, math.exp, _choose)


def batch_state_features(
    obs: np.ndarray, config: PolicyFeatureConfig = DEFAULT_POLICY_FEATURES
) -> np.ndarray:
    """φ(s) of a batch of observations (M, 6) → (M, 9), each row exactly `single_state_features`'.

    The formula runs on columns with numpy's arithmetic, minimum, maximum and where (exact IEEE
    operations, the same as on floats), but `exp` and powers per element with `math`'s: numpy's
    differ in the last bit on a few percent of states, which would make a batched episode drift from
    the same episode run one step at a time (the vector env's promise is equality, bit for bit).
    """
    columns = np.asarray(obs, dtype=np.float64).T[:6]  # float32 → float64, exactly as float() does
    phi = _features(*columns, config, np.minimum, np.maximum, _math_exp, np.where, _math_power)
    return np.stack(np.broadcast_arrays(*phi), axis=-1)


@dataclass(frozen=True)
class BatchFeatures:
    """`batch_state_features` with `config`, as a value: policies whose `batch_features` compare equal
    share one φ of a batch (`sumo_net.vector_rollout` computes it once a step for all their egos)."""

    config: PolicyFeatureConfig = DEFAULT_POLICY_FEATURES

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """φ (M, 9) of observations (M, 6)."""
        return batch_state_features(obs, self.config)


class FeatureBatching:
    """`act_batch` and `batch_features` for a policy of φ (`sumo_net.vector_rollout.FeaturePolicy`): the
    class has a `features` config and `act_features(phi (M, 9), rngs) → pedals (M,)`."""

    features: PolicyFeatureConfig

    def act_batch(self, obs: np.ndarray, rngs: Any = None) -> np.ndarray:
        """Pedals (M,) for observations (M, 6), row i's noise (if any) from `rngs[i]`: each row equals
        the policy's own call on `obs[i]` bit for bit."""
        return self.act_features(self.batch_features(obs), rngs)  # type: ignore[attr-defined]

    @property
    def batch_features(self) -> Callable[[np.ndarray], np.ndarray]:
        """The φ map `act_features` takes, observations (M, 6) → inputs (M, k), hashable: policies
        with equal maps share φ in a batch."""
        return BatchFeatures(self.features)


def _math_exp(x: np.ndarray) -> np.ndarray:
    """`math.exp` of each element (numpy's own exp differs in the last bit on some)."""
    return np.array([math.exp(value) for value in x.tolist()])


def _math_power(x: np.ndarray, exponent: int) -> np.ndarray:
    """Python's float power of each element (libm's pow; numpy's differs in the last bit on some)."""
    return np.array([value**exponent for value in x.tolist()])


def _choose(condition: bool, if_true: float, if_false: float) -> float:
    """`numpy.where` for one float."""
    return if_true if condition else if_false
