"""The exact optimum of a reward on one road: value iteration over (distance to the stop line, speed).

A recovered reward is only as good as the driver that optimising it produces, and RL from scratch
may stop short of the optimum (DDPG's return under ω falls below the demonstrators'). The car's
motion is deterministic given the pedal (`sumo_net.dynamics`, SUMO's Euler update), and the state that
the features read is (v, a, d_stop) and the road's limits at d_stop (v_lim, v_lim_next, d_lim_next) on
a known road, so the optimum of ωᵀϕ can be
computed instead of learned: dynamic programming on a grid of (d_stop, v).

With H(s) = V(s) − ωᵀϕ(s), the value less the reward of the state itself (which depends on the
previous action, the comfort term), the Bellman equation of the env's returns
(`irl.reward_features.episode_features`: the reward of s_k on every step, the terminal state's once
and ϕ_abs from then on) over a pedal p held for m steps s_1 … s_m is

    H(s_0) = max_p [ Σ_{j=1..m} γ^j ωᵀϕ(s_j) + γ^m H(s_m) ],

where a terminal s_j ends the sum with its tail, γ^j ωᵀϕ(s_j) + γ^(j+1) ωᵀϕ_abs / (1 − γ). H is
bilinear between grid points.
The policy re-plans every 0.1 s step: the pedal maximising the same held look-ahead from the exact
state. A held pedal (m > 1) is a restriction of the driver, so the planner's return is a lower bound
of the optimum that the grid resolves.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse

from irl.reward import Reward
from irl.reward_features import reward_features, tail_features_batch
from sumo_net.dynamics import Dynamics
from sumo_net.env import REST_SPEED, STATE_FIELDS, limits_ahead
from sumo_net.env_inputs import STEP_LENGTH
from sumo_net.scenario import Scenario

EVALUATION_SWEEPS = 300
"""Sweeps of policy evaluation per policy improvement in `plan` (γ^m = 0.975: 0.975³⁰⁰ ≈ 5e-4)."""


@dataclass(frozen=True)
class PlannerGrid:
    """The planner's resolution: states on a (d_stop, v) grid, a pedal grid, and the hold."""

    d_step: float = 1.0
    """Grid spacing of the distance to the stop line (m)."""
    v_step: float = 0.25
    """Grid spacing of the speed (m/s)."""
    v_max: float = 35.0
    """Top of the speed grid (m/s); faster states are clipped onto it."""
    hold: int = 5
    """Env steps a pedal is held in the look-ahead (5 × 0.1 s)."""
    brake_levels: int = 25
    """Pedal values in [−0.6, 0]: braking up to 0.6 g in steps of 0.025 (0.25 m/s²)."""
    throttle_levels: int = 21
    """Pedal values in [0, 1]: the drive force in steps of 5 %."""
    anchor: bool = True
    """Put a node of the d_stop grid on the reward's d* (`origin`). Bilinear interpolation between
    nodes cuts the peak of the stop terms at d* (`stop_linear`'s kink most), so with d* inside a cell
    the optimum came to rest up to 0.3 m short of it (bench/reward_test_roads.md); at d* = 2 m and a
    1 m grid the nodes are the same either way."""

    def origin(self, d_star: float) -> float:
        """d_stop (m) of the grid's first node: d* mod d_step when `anchor`, else 0."""
        return float(d_star % self.d_step) if self.anchor else 0.0

    def pedals(self) -> np.ndarray:
        """(A,) the pedal grid, braking then throttle, 0 once."""
        brake = -np.linspace(0.0, 0.6, self.brake_levels)[::-1]
        return np.concatenate([brake, np.linspace(0.0, 1.0, self.throttle_levels)[1:]])


def road_limits(scenario: Scenario, d_stop: np.ndarray) -> dict[str, np.ndarray]:
    """The limit columns the env reports at each distance before the stop line (m), any shape:
    `v_lim` (m/s) here, `v_lim_next` (m/s) of the next segment and `d_lim_next` (m) to its start
    (`sumo_net.env.limits_ahead`, the env's rule)."""
    positions = scenario.stop.position - np.asarray(d_stop, dtype=np.float64)
    ends = np.array([s.end for s in scenario.limits])
    speeds = np.array([s.speed for s in scenario.limits])
    columns = limits_ahead(ends, speeds, positions)
    return dict(zip(STATE_FIELDS[4:], columns, strict=True))  # v_lim, v_lim_next, d_lim_next


@dataclass(frozen=True)
class HeldLookahead:
    """The outcome of holding each pedal for m steps from each of S states: arrays (S, A)."""

    gain: np.ndarray
    """Σ_j γ^j r(s_j) up to the end of the hold or of the episode (terminal value included)."""
    d_end: np.ndarray
    """d_stop (m) at the end of the hold."""
    v_end: np.ndarray
    """Speed (m/s) at the end of the hold."""
    alive: np.ndarray
    """True where the episode is still running at the end of the hold."""


def held_lookahead(
    reward: Reward,
    gamma: float,
    scenario: Scenario,
    d: np.ndarray,
    v: np.ndarray,
    pedals: np.ndarray,
    hold: int,
) -> HeldLookahead:
    """Hold each pedal (A,) for `hold` env steps from each state (d (S,) m, v (S,) m/s).

    SUMO's Euler update: v' = max(0, v + a Δt), d' = d − v' Δt, with a from the pedal at v; the applied
    acceleration (v' − v)/Δt is the a of the next state (`sumo_net.env`)."""
    dynamics = Dynamics(scenario.vehicle)
    shape = (len(d), len(pedals))
    d = np.broadcast_to(np.asarray(d, dtype=np.float64)[:, None], shape)
    v = np.broadcast_to(np.asarray(v, dtype=np.float64)[:, None], shape)
    pedal = np.broadcast_to(pedals[None, :], shape)
    gain = np.zeros(shape)
    alive = np.ones(shape, dtype=bool)
    for j in range(1, hold + 1):
        v_next = np.maximum(v + dynamics.acceleration(pedal, v) * STEP_LENGTH, 0.0)
        a = (v_next - v) / STEP_LENGTH
        d_next = d - v_next * STEP_LENGTH
        ran = alive & (d_next < 0.0)
        stopped = alive & ~ran & (v_next < REST_SPEED)
        ended = ran | stopped
        states = {"v": v_next, "a": a, "d_stop": d_next, **road_limits(scenario, d_next)}
        reward_here = _state_reward(reward, states)
        gain += gamma**j * np.where(alive & ~ended, reward_here, 0.0)
        if ended.any():
            outcomes = np.where(ran[ended], "ran_stop", "stopped")
            final = {name: column[ended] for name, column in states.items()}
            tail = tail_features_batch(reward.feature_set, outcomes, final, gamma, reward.config)
            gain[ended] += gamma ** (j - 1) * (tail @ reward.weights)  # s_j, s_j+1, … (the tail rule)
        alive &= ~ended
        d, v = np.where(alive, d_next, d), np.where(alive, v_next, v)
    return HeldLookahead(gain, d, v, alive)


def _state_reward(reward: Reward, states: dict[str, np.ndarray]) -> np.ndarray:
    """ωᵀϕ(s) at states given as named arrays of one shape (v m/s, a m/s², d_stop m, v_lim m/s)."""
    shape = states["v"].shape
    flat = {name: column.ravel() for name, column in states.items()}
    return (reward_features(reward.feature_set, flat, reward.config) @ reward.weights).reshape(shape)


@dataclass(frozen=True)
class GridLookup:
    """Bilinear interpolation weights of points on the (d_stop, v) grid: four corners each."""

    index: np.ndarray
    """(..., 4) flat indices into the (n_d, n_v) grid."""
    weight: np.ndarray
    """(..., 4) their weights, summing to 1."""


def grid_lookup(
    d: np.ndarray, v: np.ndarray, shape: tuple[int, int], grid: PlannerGrid, origin: float
) -> GridLookup:
    """Where points (d m, v m/s; one shape) fall on the grid whose first d node is `origin` (m),
    clipped onto its edges."""
    x = np.clip((d - origin) / grid.d_step, 0.0, shape[0] - 1.0)
    y = np.clip(v / grid.v_step, 0.0, shape[1] - 1.0)
    i = np.minimum(x.astype(np.int64), shape[0] - 2)
    k = np.minimum(y.astype(np.int64), shape[1] - 2)
    fx, fy = x - i, y - k
    base = i * shape[1] + k
    index = np.stack([base, base + 1, base + shape[1], base + shape[1] + 1], axis=-1)
    weight = np.stack([(1 - fx) * (1 - fy), (1 - fx) * fy, fx * (1 - fy), fx * fy], axis=-1)
    return GridLookup(index.astype(np.int32), weight.astype(np.float32))


@dataclass(frozen=True)
class PlannedPolicy:
    """The planner's greedy driver (picklable, `sumo_net.rollout.Policy`): H on the grid, and the held
    look-ahead from the exact state at every step."""

    reward: Reward
    gamma: float
    scenario: Scenario
    grid: PlannerGrid
    h: np.ndarray
    """(n_d, n_v) H(d_stop, v) of the module docstring."""

    @cached_property
    def pedals(self) -> np.ndarray:
        """(A,) the grid's pedals, made once rather than on every step."""
        return self.grid.pedals()

    @cached_property
    def origin(self) -> float:
        """d_stop (m) of H's first row (`PlannerGrid.origin` at the reward's d*), found once."""
        return self.grid.origin(self.reward.config.d_star)

    def action_values(self, d: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(S, A) the held look-ahead's value of each pedal from states d (S,) m and v (S,) m/s."""
        ahead = held_lookahead(self.reward, self.gamma, self.scenario, d, v, self.pedals, self.grid.hold)
        lookup = grid_lookup(ahead.d_end, ahead.v_end, self.h.shape, self.grid, self.origin)
        later = (self.h.ravel()[lookup.index] * lookup.weight).sum(axis=-1)
        return ahead.gain + self.gamma**self.grid.hold * np.where(ahead.alive, later, 0.0)

    def __call__(self, obs: np.ndarray, rng: np.random.Generator) -> float:
        values = self.action_values(np.array([float(obs[2])]), np.array([float(obs[0])]))
        return float(self.pedals[int(np.argmax(values[0]))])


def plan(
    reward: Reward,
    gamma: float,
    scenario: Scenario,
    grid: PlannerGrid = PlannerGrid(),
    max_iterations: int = 100,
) -> PlannedPolicy:
    """Policy iteration of H (module docstring) on the (d_stop, v) grid of `scenario`'s approach.

    Each iteration takes the pedal that maximises the held look-ahead at every grid state (the costly
    step: every pedal), then evaluates that choice with `EVALUATION_SWEEPS` sweeps of
    H ← g_π + γ^m P_π H (a sparse matrix: each row interpolates between 4 grid points; cheap), warm
    from the last H. It stops when the choice no longer changes."""
    origin = grid.origin(reward.config.d_star)
    n_d = int(np.ceil((scenario.stop.position - origin) / grid.d_step)) + 1  # the last node ≥ the start
    d_axis = origin + grid.d_step * np.arange(n_d)
    v_axis = np.arange(0.0, grid.v_max + grid.v_step / 2, grid.v_step)
    d, v = (x.ravel() for x in np.meshgrid(d_axis, v_axis, indexing="ij"))
    ahead = held_lookahead(reward, gamma, scenario, d, v, grid.pedals(), grid.hold)
    shape = (len(d_axis), len(v_axis))
    lookup = grid_lookup(ahead.d_end, ahead.v_end, shape, grid, origin)
    carry = (gamma**grid.hold * ahead.alive)[..., None] * lookup.weight
    h = np.zeros(len(d))
    choice = np.full(len(d), -1)
    rows = np.arange(len(d))
    for _ in range(max_iterations):
        values = ahead.gain + (h[lookup.index] * carry).sum(axis=-1)
        new_choice = values.argmax(axis=1)
        if np.array_equal(new_choice, choice):
            break
        choice = new_choice
        transitions = scipy.sparse.csr_matrix(
            (carry[rows, choice].ravel(), lookup.index[rows, choice].ravel(), 4 * np.arange(len(d) + 1)),
            shape=(len(d), len(d)),
        )
        gain = ahead.gain[rows, choice]
        for _ in range(EVALUATION_SWEEPS):
            h = gain + transitions @ h
    return PlannedPolicy(reward, gamma, scenario, grid, h.reshape(shape))
