"""The registry of reward terms: every ϕ_i that a reward r = ωᵀϕ(s) may use, each named once.

A term is one function of the state columns (`State`: v m/s, a m/s², d_stop m, v_lim m/s, v_lim_next m/s,
d_lim_next m; `sumo_net.env.STATE_FIELDS`), its unit, the columns it reads, and its absorbing value after
`ran_stop` (after `stopped` the absorbing state is the car at rest, v = a = 0, where the term is
evaluated as it is: docs/reward.md#the-terminal-state-then-the-absorbing-state,
`irl.reward_features.tail_features_batch`).

One formula serves floats (the env's per-step path: `math` and builtins, no numpy on scalars) and numpy
arrays (steps, episodes, batches, the planner's grid): `_ops` picks the maths by the operands' type, as
`sumo_net.dynamics` does.

The terms:

- `stop` (ϕ1 of every set, paper eq. 10, σ per dimension):
  exp(−½ (((v − v*)/σ_v)² + ((d_stop − d*)/σ_d)²)) − 1.
- `paper_speed` (paper eq. 11, m/s): min(0, v_lim − v).
- `paper_comfort` (paper eq. 12, m/s²): min(0, 0.5 g − |a|).
- `speed` (`smooth`): −(|v|/v_lim)^p, p = `RewardConfig.speed_exponent`.
- `comfort` (`smooth`): −(a/g)².
- `braking`: −(min(0, a)/g)², throttle free.
- `throttle`: −(max(0, a)/g)², braking free: comfort's throttle half, to go with a braking basis.
- `overspeed`: −((v − k v_lim)₊ / v_lim)², only above the limit (the rule the map states); k =
  `RewardConfig.cruise_share`, 1 (the limit itself) unless measured from the demonstrations
  (`irl.demo_constants`: the share of the limit the demonstrator cruises at).
- `anticipation`: −((v − v_safe)₊ / v_lim)², v_safe = √((k v_lim_next)² + 2 b_c d_lim_next): the
  speed from which a comfortable deceleration b_c still reaches the next limit's cruise k v_lim_next
  at its start.
- `overspeed_linear`, `anticipation_linear`: the same hinges unsquared, −(v − bound)₊ / v_lim. A
  squared hinge's marginal cost is zero at its bound, so any pull toward speed (the stop term's −1 per
  step is a time cost) holds its optimum a little above the bound; a linear hinge is an exact penalty:
  with a finite weight the optimum sits on the bound. `overspeed_linear` is the paper's eq. 11 per unit
  of the limit at k = 1: `paper_speed` / v_lim. The linear pair is the rule terms' default
  (configs/family_rules.toml); the squared pair stays a measured candidate (bench/reward_terms.md).
- `stop_demand`: −((v − v_stop)₊ / v_lim)², v_stop = √(2 b_c (d_stop − d*)₊): the braking demand
  v²/(2 (d_stop − d*)) beyond b_c, written as the equivalent speed excess so that it stays bounded
  at the line (the demand itself grows without bound as d_stop → d*).
- `progress`: min(1, v/v_lim): speed is wanted up to the limit, without the power term's penalty.
- `hard_braking`: −((−a − b_c)₊ / g)²: only braking harder than the comfortable b_c costs.
- `braking_over_1_5` … `braking_over_3_5` (the braking basis): −(−a − b_k)₊ / g at b_k = 1.5, 2.0,
  2.5, 3.0, 3.5 m/s² (`BRAKING_BASIS_MS2`), linear hinges on the braking. Braking at a constant
  b from v costs, per unit of v, ω_stop/(2b) of time (the stop term's −1 per step over the extra time
  v/(2b)) plus f(b)/b, f the per-step braking cost; the least cost sits where f'(b) b − f(b) = ω_stop/2.
  Comfort's f = ω_c (b/g)² gives f'b − f = ω_c b²/g², one ratio for every driver; a linear hinge at b_k
  adds the step ω_k b_k / g from b_k on, so with weights ω_k the optimum brakes at the first b_k whose
  step (with comfort's part) covers ω_stop/2. Meant to let GIRL's weights choose the braking; measured,
  GIRL weights only the lowest hinge of a basis, so the one hinge at b_c is the useful one
  (docs/reward.md#the-braking-basis).
- `comfort_over_b_c`: −(a₊/g)² − ((−a − b_c)₊/g)², comfort with the demonstrator's comfortable
  deceleration b_c free: the throttle costs as in `comfort` (which holds the speed rule where a limit
  rises), braking only beyond b_c. One weight ω sets both, and with it the braking level
  b* = √(b_c² + g² ω_stop / (2 ω)) ≥ b_c (f'b − f = ω (b² − b_c²)/g² = ω_stop/2), so the level stays
  near b_c whatever the ratio GIRL recovers, where `comfort`'s b* = g √(ω_stop / (2 ω_c)) is the ratio.
- `comfort_over_b_c_linear`: −(a₊/g)² − (−a − b_c)₊/g, the braking part a linear hinge: the optimum
  brakes exactly at b_c once ω b_c / g ≥ ω_stop / 2 (an exact penalty, docs/reward.md#the-braking-basis).
- `braking_over_b_c`: −(−a − b_c)₊/g, that braking half alone (a style term beside `throttle`).
- `stop_linear`: exp(−½ ((v − v*)/σ_v)² − |d_stop − d*|/σ_d) − 1, ϕ1 with a Laplace kink in d_stop. At
  rest ϕ1's Gaussian bottom is flat, so the stop term's own −1 per step (a time cost) makes the optimum
  come to rest σ_d² (1 − γ)/(v Δt) before d* (0.33 m from 15 m/s); the kink's slope 1/σ_d per step is
  an exact penalty on where the car rests (docs/reward.md#where-the-optimum-comes-to-rest).

- `stop_headway_linear`: −(v − v_h)₊ / v_lim, v_h = −b_c τ + √((b_c τ + v_r)² + 2 b_c (d_stop − d*)₊)
  (τ = `RewardConfig.stop_headway`, v_r = `sumo_net.env.REST_SPEED`): the Gipps/Krauss safe speed toward
  a standing obstacle at d*, with a reaction time τ, so that v_h(d*) = v_r. Along v_h the deceleration is
  b_c v/(v + b_c τ): near b_c while fast, soft in the last metres, where v_h ≈ (d_stop − d*)/τ creeps
  to rest, as SUMO's drivers do (their braking falls from 1.8 m/s² 10 m before rest to 0.4 at 0.5 m,
  normal style; docs/reward.md#the-approachs-headway). A braking cost on a alone cannot give that
  shape: its optimum brakes at one level (b_c) and arrives sooner. At τ = 0 v_h is `stop_demand`'s
  bound v_stop (up to v_r), the hinge unsquared.

Jerk is not a term: it needs the acceleration before the previous one, which the state does not hold
(the env's state has only the last applied a), so it could not be a function of s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from irl.reward_config import RewardConfig
from sumo_net.dynamics import Value
from sumo_net.env import REST_SPEED
from sumo_net.errors import InputError

COLUMNS = ("v", "a", "d_stop", "v_lim", "v_lim_next", "d_lim_next")
"""The state columns a term may read (`sumo_net.env.STATE_FIELDS` without the time)."""


class State(NamedTuple):
    """The columns of one or many states (floats, or arrays of one broadcastable shape); a column no
    term of the set reads may be None."""

    v: Value | None = None
    a: Value | None = None
    d_stop: Value | None = None
    v_lim: Value | None = None
    v_lim_next: Value | None = None
    d_lim_next: Value | None = None


class Ops(NamedTuple):
    """The maths of one kind of operand: `math` and builtins for floats, numpy for arrays."""

    exp: Callable
    sqrt: Callable
    minimum: Callable
    maximum: Callable


_FLOAT_OPS = Ops(math.exp, math.sqrt, min, max)
_ARRAY_OPS = Ops(np.exp, np.sqrt, np.minimum, np.maximum)


def _ops(*values: Value | None) -> Ops:
    """The `Ops` for these operands: numpy's if any is an array."""
    return _ARRAY_OPS if any(isinstance(x, np.ndarray) for x in values) else _FLOAT_OPS


@dataclass(frozen=True)
class Term:
    """One reward term: `value(state, config)`, its unit, the columns it reads, and ϕ_abs after
    `ran_stop` (the goal never reached: −1 for `stop`, 0 for the others)."""

    name: str
    unit: str
    value: Callable[[State, RewardConfig], Value]
    reads: tuple[str, ...]
    ran_stop: float = 0.0


def stop(s: State, c: RewardConfig) -> Value:
    """ϕ1, the Gaussian bump at μ = (v*, d*) minus 1, in [−1, 0] (paper eq. 10, σ per dimension)."""
    z_v = (s.v - c.v_star) / c.sigma_v
    z_d = (s.d_stop - c.d_star) / c.sigma_d
    return _ops(s.v, s.d_stop).exp(-0.5 * (z_v * z_v + z_d * z_d)) - 1.0


def paper_speed(s: State, c: RewardConfig) -> Value:
    """Paper eq. 11 (m/s): min(0, v_lim − v)."""
    return _ops(s.v, s.v_lim).minimum(0.0, s.v_lim - s.v)


def paper_comfort(s: State, c: RewardConfig) -> Value:
    """Paper eq. 12 (m/s²): min(0, 0.5 g − |a|)."""
    return _ops(s.a).minimum(0.0, c.comfort_g * c.g - abs(s.a))


def speed(s: State, c: RewardConfig) -> Value:
    """The `smooth` speed term: −(|v|/v_lim)^p (p = `speed_exponent`, 8)."""
    return -((abs(s.v) / s.v_lim) ** c.speed_exponent)


def comfort(s: State, c: RewardConfig) -> Value:
    """The `smooth` comfort term: −(a/g)²."""
    a_g = s.a / c.g
    return -(a_g * a_g)


def braking(s: State, c: RewardConfig) -> Value:
    """Comfort charged on braking only: −(min(0, a)/g)²."""
    braking_g = _ops(s.a).minimum(0.0, s.a) / c.g
    return -(braking_g * braking_g)


def throttle(s: State, c: RewardConfig) -> Value:
    """Comfort charged on the throttle only: −(max(0, a)/g)²."""
    throttle_g = _ops(s.a).maximum(0.0, s.a) / c.g
    return -(throttle_g * throttle_g)


def comfort_over_b_c(s: State, c: RewardConfig) -> Value:
    """−(max(0, a)/g)² − ((−a − b_c)₊/g)²: the throttle squared, braking squared beyond b_c only."""
    return throttle(s, c) + hard_braking(s, c)


def comfort_over_b_c_linear(s: State, c: RewardConfig) -> Value:
    """−(max(0, a)/g)² − (−a − b_c)₊/g: the throttle squared, braking beyond b_c a linear hinge."""
    return throttle(s, c) + braking_over_b_c(s, c)


def braking_over_b_c(s: State, c: RewardConfig) -> Value:
    """−(−a − b_c)₊/g: braking beyond the demonstrator's comfortable deceleration b_c, a linear hinge
    (`comfort_over_b_c_linear`'s braking half, a style term of its own beside `throttle`)."""
    return braking_over(c.comfortable_decel)(s, c)


def stop_linear(s: State, c: RewardConfig) -> Value:
    """exp(−½ ((v − v*)/σ_v)² − |d_stop − d*|/σ_d) − 1, in [−1, 0]: ϕ1 with its distance part a
    Laplace kink, an exact penalty on where the car comes to rest."""
    z_v = (s.v - c.v_star) / c.sigma_v
    return _ops(s.v, s.d_stop).exp(-0.5 * z_v * z_v - abs(s.d_stop - c.d_star) / c.sigma_d) - 1.0


def _share_over(v: Value, bound: Value, v_lim: Value) -> Value:
    """(v − bound)₊ / v_lim ≥ 0: the share of the limit by which v exceeds `bound` (m/s)."""
    return _ops(v, bound).maximum(0.0, v - bound) / v_lim


def _excess(v: Value, bound: Value, v_lim: Value) -> Value:
    """−((v − bound)₊ / v_lim)²: the squared share of the limit by which v exceeds `bound` (m/s)."""
    over = _share_over(v, bound, v_lim)
    return -(over * over)


def _safe_speed(s: State, c: RewardConfig) -> Value:
    """v_safe = √((k v_lim_next)² + 2 b_c d_lim_next) (m/s), k = `cruise_share`: the speed from which
    braking at b_c reaches the next limit's cruise k v_lim_next at its start."""
    ops = _ops(s.v, s.v_lim_next, s.d_lim_next)
    v_next = c.cruise_share * s.v_lim_next
    return ops.sqrt(v_next * v_next + 2.0 * c.comfortable_decel * s.d_lim_next)


def overspeed(s: State, c: RewardConfig) -> Value:
    """−((v − k v_lim)₊ / v_lim)², k = `cruise_share`: zero at or below k times the limit."""
    return _excess(s.v, c.cruise_share * s.v_lim, s.v_lim)


def anticipation(s: State, c: RewardConfig) -> Value:
    """−((v − v_safe)₊ / v_lim)², v_safe = √((k v_lim_next)² + 2 b_c d_lim_next) (m/s)."""
    return _excess(s.v, _safe_speed(s, c), s.v_lim)


def overspeed_linear(s: State, c: RewardConfig) -> Value:
    """−(v − k v_lim)₊ / v_lim, k = `cruise_share`: the exact-penalty hinge (at k = 1 paper eq. 11
    divided by v_lim)."""
    return -_share_over(s.v, c.cruise_share * s.v_lim, s.v_lim)


def anticipation_linear(s: State, c: RewardConfig) -> Value:
    """−(v − v_safe)₊ / v_lim, v_safe = √((k v_lim_next)² + 2 b_c d_lim_next) (m/s): exact penalty."""
    return -_share_over(s.v, _safe_speed(s, c), s.v_lim)


def stop_demand(s: State, c: RewardConfig) -> Value:
    """−((v − v_stop)₊ / v_lim)², v_stop = √(2 b_c (d_stop − d*)₊) (m/s)."""
    ops = _ops(s.v, s.d_stop)
    v_stop = ops.sqrt(2.0 * c.comfortable_decel * ops.maximum(0.0, s.d_stop - c.d_star))
    return _excess(s.v, v_stop, s.v_lim)


def headway_speed(s: State, c: RewardConfig) -> Value:
    """v_h = −b_c τ + √((b_c τ + v_r)² + 2 b_c (d_stop − d*)₊) (m/s), τ = `stop_headway` (s), v_r =
    `REST_SPEED`: the speed that brakes along the headway curve to rest (v_r) at d*."""
    ops = _ops(s.d_stop)
    b_tau = c.comfortable_decel * c.stop_headway
    room = 2.0 * c.comfortable_decel * ops.maximum(0.0, s.d_stop - c.d_star)
    return ops.sqrt((b_tau + REST_SPEED) ** 2 + room) - b_tau


def stop_headway_linear(s: State, c: RewardConfig) -> Value:
    """−(v − v_h)₊ / v_lim, v_h = `headway_speed` (m/s): an exact penalty on approaching the stop
    faster than the style's headway curve."""
    return -_share_over(s.v, headway_speed(s, c), s.v_lim)


def hard_braking(s: State, c: RewardConfig) -> Value:
    """−((−a − b_c)₊ / g)²: braking beyond the comfortable deceleration b_c, in g, squared."""
    beyond = _ops(s.a).maximum(0.0, -s.a - c.comfortable_decel) / c.g
    return -(beyond * beyond)


def progress(s: State, c: RewardConfig) -> Value:
    """min(1, v/v_lim): speed wanted up to the limit (≥ 0, the only term that rewards)."""
    return _ops(s.v, s.v_lim).minimum(1.0, s.v / s.v_lim)


BRAKING_BASIS_MS2 = (1.5, 2.0, 2.5, 3.0, 3.5)
"""b_k (m/s²) of the braking basis: the `normal` driver's b_c 2.5 (SUMO's `decel` draw 2.1–2.9) and
steps of 0.5 either way, toward where the `conservative` and `aggressive` styles brake
(bench/reward_test_roads.md)."""


def braking_over(b_k: float) -> Callable[[State, RewardConfig], Value]:
    """The basis term at b_k (m/s²): a function −(−a − b_k)₊ / g of the state."""

    def value(s: State, c: RewardConfig) -> Value:
        return -_ops(s.a).maximum(0.0, -s.a - b_k) / c.g

    value.__doc__ = f"−(−a − {b_k})₊ / g: braking beyond {b_k} m/s², in g (a linear hinge)."
    return value


def basis_name(b_k: float) -> str:
    """`braking_over_1_5` for 1.5 m/s² (no dot: a term name may be a TOML key of `rules`)."""
    return "braking_over_" + f"{b_k:g}".replace(".", "_")


TERMS: dict[str, Term] = {
    term.name: term
    for term in (
        Term("stop", "1", stop, ("v", "d_stop"), ran_stop=-1.0),
        Term("paper_speed", "m/s", paper_speed, ("v", "v_lim")),
        Term("paper_comfort", "m/s²", paper_comfort, ("a",)),
        Term("speed", "1", speed, ("v", "v_lim")),
        Term("comfort", "1", comfort, ("a",)),
        Term("braking", "1", braking, ("a",)),
        Term("throttle", "1", throttle, ("a",)),
        Term("overspeed", "1", overspeed, ("v", "v_lim")),
        Term("anticipation", "1", anticipation, ("v", "v_lim", "v_lim_next", "d_lim_next")),
        Term("overspeed_linear", "1", overspeed_linear, ("v", "v_lim")),
        Term(
            "anticipation_linear",
            "1",
            anticipation_linear,
            ("v", "v_lim", "v_lim_next", "d_lim_next"),
        ),
        Term("stop_demand", "1", stop_demand, ("v", "d_stop", "v_lim")),
        Term("progress", "1", progress, ("v", "v_lim")),
        Term("hard_braking", "1", hard_braking, ("a",)),
        Term("comfort_over_b_c", "1", comfort_over_b_c, ("a",)),
        Term("comfort_over_b_c_linear", "1", comfort_over_b_c_linear, ("a",)),
        Term("braking_over_b_c", "1", braking_over_b_c, ("a",)),
        Term("stop_linear", "1", stop_linear, ("v", "d_stop"), ran_stop=-1.0),
        Term("stop_headway_linear", "1", stop_headway_linear, ("v", "d_stop", "v_lim")),
        *(Term(basis_name(b_k), "1", braking_over(b_k), ("a",)) for b_k in BRAKING_BASIS_MS2),
    )
}
"""Every reward term, by name."""

FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "paper": ("stop", "paper_speed", "paper_comfort"),
    "smooth": ("stop", "speed", "comfort"),
    "braking": ("stop", "speed", "braking"),
}
"""The named feature sets (docs/reward.md#reward-features): `paper`, the paper's equations;
`smooth`, the same intentions with terms that vary on every step; `braking`, `smooth` with comfort
charged on braking only. A config may instead list term names."""


FeatureSpec = str | tuple[str, ...]
"""A feature set: the name of one of `FEATURE_SETS`, or a tuple of term names."""


def check_feature_set(spec: str | Sequence[str]) -> FeatureSpec:
    """`spec` as a `FeatureSpec` (a list becomes a tuple) if it names a set or lists known terms, each
    once; otherwise `InputError` (a ValueError) naming the unknown name and the choices."""
    if isinstance(spec, str):
        if spec not in FEATURE_SETS:
            raise InputError(
                f"unknown reward feature set {spec!r} (choose from {', '.join(FEATURE_SETS)}, "
                "or list terms)"
            )
        return spec
    names = tuple(spec)
    if not names or not all(isinstance(n, str) for n in names):
        raise InputError(f"a feature set lists one or more term names, got {list(names)!r}")
    unknown = [n for n in names if n not in TERMS]
    if unknown:
        raise InputError(
            f"unknown reward term(s) {', '.join(map(repr, unknown))} (known: {', '.join(TERMS)})"
        )
    if len(set(names)) != len(names):
        raise InputError(f"a feature set names each term once, got {list(names)!r}")
    return names


def terms_of(spec: str | Sequence[str]) -> tuple[str, ...]:
    """The term names of a feature set (a set's name or a list of terms), in column order."""
    spec = check_feature_set(spec)
    return FEATURE_SETS[spec] if isinstance(spec, str) else spec


def columns_read(terms: Sequence[str]) -> tuple[str, ...]:
    """The state columns that any of `terms` reads, in `COLUMNS` order."""
    read = {column for name in terms for column in TERMS[name].reads}
    return tuple(column for column in COLUMNS if column in read)


def ran_stop_features(terms: Sequence[str]) -> np.ndarray:
    """(q,) ϕ_abs after running the stop sign: each term's `ran_stop` value."""
    return np.array([TERMS[name].ran_stop for name in terms])
