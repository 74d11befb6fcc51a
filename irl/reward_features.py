"""Reward features ϕ(s) of the paper's section IV-C, the `smooth` variant, and the absorbing tail.

The reward is linear in three features, r = ωᵀϕ(s), one per intention of the paper's section IV-C
(eqs. 10–12):
stop in front of the sign (`stop`, ϕ1), keep to the limit (`speed`, ϕ2), drive comfortably
(`comfort`, ϕ3). Two sets (docs/design.md, "Reward learning"):

- `paper`: the paper's equations. Its hinges ϕ2 and ϕ3 are exactly 0 on ordinary driving, so their GIRL
  Jacobian columns vanish on a driver that never speeds or brakes hard (docs/design.md's known failure).
- `smooth`: the same intentions with terms that vary on every step (a power of v/v_lim for speed, a
  quadratic for comfort), so that each column carries information.
- `braking`: `smooth` with comfort charged on braking only, −(min(0, a)/g)², a candidate: under it the
  expert is closer to stationary (`bench/feature_screen.md`).

Features are computed from the state s_k in which the action was taken (docs/design.md's data rows). The
terminal state s_T counts once with its own features (so the last braking step enters ϕ3), and is then
absorbing (docs/design.md, "Episodes, the absorbing terminal state, and success"): γ ϕ(s_T) + γ²/(1 − γ)
· ϕ_abs is added to the last step's features (`tail_features`), and `episode_features` is what GIRL and
RL returns use.

One formula serves floats (the env's per-step hot path, `features_of_state`) and numpy arrays (steps,
episodes, batches, `reward_features`): the maths is written once, with `math`/numpy chosen by the
operands' type, as in `sumo_net.dynamics`.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from sumo_net.dynamics import G, Value
from sumo_net.env import OBS_FIELDS, STATE_FIELDS
from sumo_net.errors import InputError, check_known_keys
from sumo_net.trajectory import Trajectory

FEATURE_SETS = ("paper", "smooth", "braking")
"""The reward feature sets `reward_features` knows."""

FEATURE_NAMES = ("stop", "speed", "comfort")

PAPER_WEIGHTS = (0.5512, 0.1562, 0.2926)
"""The ω the paper recovered from its human for the `paper` features (section IV-C): a reference."""
"""Names of the three features (ϕ1, ϕ2, ϕ3), the same in both sets; columns of every (n, 3) array."""

OUTCOMES = ("stopped", "ran_stop", "timeout")
"""Episode outcomes (`info["outcome"]` of the env); each has its own tail."""

RAN_STOP_FEATURES = (-1.0, 0.0, 0.0)
"""ϕ_abs after running the stop sign: the goal is never reached, the worst ϕ1 forever."""


@dataclass(frozen=True)
class RewardConfig:
    """The reward features' constants, SI units (a run's config holds them; `from_dict`/`as_dict`).

    ϕ1's σ is per dimension (docs/design.md departs from the paper's single σ: sigma_v == sigma_d is it).
    """

    d_star: float = 2.0
    """d*, ideal distance (m) to the stop line at rest: μ's second component (stop 2 m before it)."""
    v_star: float = 0.0
    """v*, ideal speed (m/s) at the stop: μ's first component."""
    sigma_v: float = 2.0
    """σ of ϕ1 along the speed (m/s); 2 m/s (7 km/h) so that coming to rest scores, crawling does not."""
    sigma_d: float = 10.0
    """σ of ϕ1 along d_stop (m); 10 m keeps the optimum at d* (50 m moves it ~20 m short) and,
    unlike 5 m, grades stops up to ~25 m short (15 m short: ϕ1 = −0.57, not −0.97) instead of ≈ failing.
    """
    comfort_g: float = 0.5
    """Comfort limit of the paper's ϕ3 as a share of g (the paper's 0.5 g)."""
    g: float = G
    """Gravitational acceleration (m/s²)."""
    speed_exponent: float = 8.0
    """Exponent p of the `smooth` speed term −(v/v_lim)^p. 8, not IDM's free-road δ = 4: the exact
    optimum of GIRL's ω under p = 4 holds a start above the limit (16 % over from 70 km/h), under p = 8
    it settles to the limit in 3 s like the demonstrator (`bench/reward_optimum.md`)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise InputError(f"reward config {f.name} must be a finite number, got {value!r}")
        for name in ("sigma_v", "sigma_d", "comfort_g", "g", "speed_exponent"):
            if getattr(self, name) <= 0.0:
                raise InputError(f"reward config {name} must be positive, got {getattr(self, name)}")

    def as_dict(self) -> dict[str, float]:
        """The constants as a plain dict (for JSON/TOML configs and run records)."""
        return asdict(self)

    @staticmethod
    def from_dict(values: Mapping[str, Any]) -> RewardConfig:
        """A config from a mapping of field names; missing fields keep their defaults.

        Raises `InputError` (a ValueError) naming an unknown key and the known ones, or a bad value.
        """
        check_known_keys(values, [f.name for f in fields(RewardConfig)], "reward config key(s)")
        return RewardConfig(**values)

    @staticmethod
    def from_file(path: str | Path) -> RewardConfig:
        """A config from a JSON (`.json`) or TOML (`.toml`) file holding one flat table of fields."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as error:
            raise InputError(f"{path}: cannot read ({error.strerror})") from None
        try:
            values = tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
        except (json.JSONDecodeError, tomllib.TOMLDecodeError) as error:
            raise InputError(f"{path}: malformed {path.suffix[1:] or 'JSON'} ({error})") from None
        if not isinstance(values, dict):
            raise InputError(f"{path}: expected a table of reward config fields")
        try:
            return RewardConfig.from_dict(values)
        except InputError as error:
            raise InputError(f"{path}: {error}") from None


DEFAULT_CONFIG = RewardConfig()


def _math(*values: float | np.ndarray) -> tuple[Callable, Callable]:
    """`(exp, minimum)` for these operands: `math`'s and builtins for floats, numpy's for arrays."""
    if any(isinstance(x, np.ndarray) for x in values):
        return np.exp, np.minimum
    return math.exp, min


def _stop(v: Value, d_stop: Value, c: RewardConfig) -> Value:
    """ϕ1 of both sets: the Gaussian bump at μ = (v*, d*), minus 1, so in [−1, 0]."""
    exp, _ = _math(v, d_stop)
    z_v = (v - c.v_star) / c.sigma_v
    z_d = (d_stop - c.d_star) / c.sigma_d
    return exp(-0.5 * (z_v * z_v + z_d * z_d)) - 1.0  # eq. 10 (ϕ1), σ per dimension (docs/design.md)


def _paper(v: Value, a: Value, d_stop: Value, v_lim: Value, c: RewardConfig) -> tuple[Value, ...]:
    _, minimum = _math(v, a, d_stop, v_lim)
    speed = minimum(0.0, v_lim - v)  # paper eq. 11: ϕ2 = min(0, v_lim − v_x), m/s
    comfort = minimum(0.0, c.comfort_g * c.g - abs(a))  # paper eq. 12: ϕ3 = min(0, 0.5 g − |a|), m/s²
    return _stop(v, d_stop, c), speed, comfort


def _smooth(v: Value, a: Value, d_stop: Value, v_lim: Value, c: RewardConfig) -> tuple[Value, ...]:
    ratio = abs(v) / v_lim
    speed = -(ratio**c.speed_exponent)  # docs/design.md `smooth` ϕ2 = −(v/v_lim)^p, p = 8 by default
    a_g = a / c.g
    comfort = -(a_g * a_g)  # docs/design.md `smooth` ϕ3 = −(a/g)²
    return _stop(v, d_stop, c), speed, comfort


def _braking(v: Value, a: Value, d_stop: Value, v_lim: Value, c: RewardConfig) -> tuple[Value, ...]:
    stop, speed, _ = _smooth(v, a, d_stop, v_lim, c)
    _, minimum = _math(v, a, d_stop, v_lim)
    braking_g = minimum(0.0, a) / c.g
    return stop, speed, -(braking_g * braking_g)  # ϕ3 = −(min(0, a)/g)²: throttle is free


_SETS: dict[str, Callable[..., tuple[Value, ...]]] = {
    "paper": _paper,
    "smooth": _smooth,
    "braking": _braking,
}


def check_feature_set(name: str) -> str:
    """`name` if it is one of `FEATURE_SETS`; otherwise `InputError` (a ValueError) listing them."""
    if name not in _SETS:
        raise InputError(f"unknown reward feature set {name!r} (choose from {', '.join(FEATURE_SETS)})")
    return name


def features_of_state(
    name: str, v: Value, a: Value, d_stop: Value, v_lim: Value, config: RewardConfig = DEFAULT_CONFIG
) -> tuple[Value, Value, Value]:
    """(ϕ1, ϕ2, ϕ3) of feature set `name` at speed v (m/s), acceleration a (m/s²), distance to the
    stop line d_stop (m) and limit v_lim (m/s > 0).

    Plain floats in, plain floats out (the per-step path: no numpy); arrays of any broadcastable
    shapes in, arrays out. Features: see the module docstring and the paper's section IV-C.
    """
    return _SETS[check_feature_set(name)](v, a, d_stop, v_lim, config)


def state_columns(states: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The (v, a, d_stop, v_lim) columns, each (n,) float64, of some states.

    `states` is a `Trajectory` (all its T + 1 states), a DataFrame or mapping of named columns, or a
    2-D array of rows in `STATE_FIELDS` order (n, 7) or `OBS_FIELDS` order (n, 6, observations).
    """
    names = ("v", "a", "d_stop", "v_lim")
    if isinstance(states, np.ndarray):
        if states.ndim != 2 or states.shape[1] not in (len(STATE_FIELDS), len(OBS_FIELDS)):
            raise ValueError(
                f"state array must be (n, {len(STATE_FIELDS)}) in STATE_FIELDS order or "
                f"(n, {len(OBS_FIELDS)}) in OBS_FIELDS order, got shape {states.shape}"
            )
        order = STATE_FIELDS if states.shape[1] == len(STATE_FIELDS) else OBS_FIELDS
        return tuple(np.asarray(states[:, order.index(n)], dtype=np.float64) for n in names)
    return tuple(np.atleast_1d(np.asarray(states[n], dtype=np.float64)) for n in names)


def reward_features(name: str, states: Any, config: RewardConfig = DEFAULT_CONFIG) -> np.ndarray:
    """Features of set `name` ("paper" or "smooth") at each of n states: (n, 3), columns `FEATURE_NAMES`.

    `states`: anything `state_columns` takes. No tail is added here (see `episode_features`).
    """
    function = _SETS[check_feature_set(name)]
    v, a, d_stop, v_lim = state_columns(states)
    return np.column_stack(np.broadcast_arrays(*function(v, a, d_stop, v_lim, config)))


def tail_features_batch(
    name: str,
    outcomes: Sequence[str] | np.ndarray,
    final_states: Any,
    gamma: float,
    config: RewardConfig = DEFAULT_CONFIG,
) -> np.ndarray:
    """The terminal tail of N episodes, (N, 3): what s_T, s_T+1, … add after the last action step.

    `final_states`: the N terminal states s_T (anything `state_columns` takes: v m/s, a m/s² of the last
    action, d_stop m, v_lim m/s). docs/design.md's rule, the one used by every return, gradient, GIRL
    estimate and RL target: the terminal state counts once with its own features, its last braking
    included, and then the absorbing state forever,

        tail = γ ϕ(s_T) + γ²/(1 − γ) · ϕ_abs,
        `stopped` → ϕ_abs = ϕ(v = 0, a = 0, d_stop = d_T) (at rest only ϕ1 can be ≠ 0);
        `ran_stop` → ϕ_abs = (−1, 0, 0); `timeout` → no tail (a truncated episode is bootstrapped).
    """
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"gamma must be in (0, 1), got {gamma}")
    outcomes = np.asarray(outcomes, dtype=str)
    v, a, d_final, v_lim = state_columns(final_states)
    if outcomes.ndim != 1 or outcomes.shape != d_final.shape:
        raise ValueError(f"outcomes {outcomes.shape} and final states {d_final.shape} must match")
    unknown = sorted(set(outcomes.tolist()) - set(OUTCOMES))
    if unknown:
        raise ValueError(f"unknown outcome(s) {', '.join(map(repr, unknown))} (expected {OUTCOMES})")
    terminal = reward_features(name, {"v": v, "a": a, "d_stop": d_final, "v_lim": v_lim}, config)
    zeros = np.zeros_like(d_final)
    at_rest = reward_features(  # any positive v_lim: ϕ2 = ϕ3 = 0 at v = 0, a = 0 in every set
        name, {"v": zeros, "a": zeros, "d_stop": d_final, "v_lim": zeros + 1.0}, config
    )
    phi_abs = np.where((outcomes == "stopped")[:, None], at_rest, np.array(RAN_STOP_FEATURES))
    return terminal_tail(terminal, phi_abs, outcomes, gamma)


def terminal_tail(
    terminal: np.ndarray, absorbing: np.ndarray, outcomes: np.ndarray, gamma: float
) -> np.ndarray:
    """γ ϕ(s_T) + γ²/(1 − γ) ϕ_abs, (N, q), from ϕ(s_T) (N, q) and ϕ_abs (N, q); 0 for a `timeout`.

    The rule of docs/design.md for any features (`tail_features_batch` gives ϕ(s_T) and ϕ_abs of a
    feature set)."""
    tail = gamma * terminal + gamma**2 / (1.0 - gamma) * absorbing
    return np.where((np.asarray(outcomes) == "timeout")[:, None], 0.0, tail)


def tail_features(
    name: str, outcome: str, final_state: Any, gamma: float, config: RewardConfig = DEFAULT_CONFIG
) -> np.ndarray:
    """The tail of one episode, (3,): `tail_features_batch` for N = 1 (the same rule). `final_state`
    is s_T: a mapping of `STATE_FIELDS` (the env's `info["state"]`), or what `state_columns` takes."""
    return tail_features_batch(name, [outcome], final_state, gamma, config)[0]


def episode_features(
    name: str, episode: Trajectory, gamma: float, config: RewardConfig = DEFAULT_CONFIG
) -> np.ndarray:
    """Features of one episode's T action steps, (T, 3), with the terminal tail added to the last row.

    Row k is ϕ(s_k) for the state the k-th action was taken in (docs/design.md's data rows); the last row
    also holds `tail_features` of the terminal state s_T (the trajectory's last state), so Σ_k γ^k row_k
    is the episode's discounted feature sum including s_T, s_T+1, … (what GIRL and RL returns use).
    """
    features = reward_features(name, episode.states[:-1], config)
    if len(features) == 0:
        raise ValueError("an episode needs at least one action step")
    features[-1] += tail_features(name, episode.outcome, episode.states[-1:], gamma, config)
    return features
