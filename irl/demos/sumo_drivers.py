"""SUMO's own driver model as a synthetic expert, in driving styles, with deliberately bad episodes.

SUMO drives the ego (its car-following model, default speed mode: it obeys the limit and halts at the
stop line by itself). The state is read by the same env code as for any policy, and the recorded pedal
is the one that reproduces SUMO's applied acceleration through the inverse dynamics (clipped to
[-1, 1]; `clip_rate` counts the saturated ones).

Styles are vType presets in the scenario's route file (`style_<name>`), so a person can edit or add
one. A driver is one draw of its style's parameters around the preset: a `<param key="draw.ATTR"
value="LO HI"/>` entry makes attribute ATTR uniform in [LO, HI] (SUMO's IDM ignores `sigma`, so variety
comes from the parameters). `plan_episodes` draws a driver per episode (one style); `plan_mixed` draws
several drivers per style and keeps each one's draw over its episodes (a mixed set,
docs/demonstrations.md#mixed-sets).

The paper's 150 demonstrations held 30 deliberately bad ones; ours come in three kinds:
- `speeding`: the driver's speedFactor is drawn in [1.10, 1.20] (10–20 % over the limit), and the
  episode starts at that speed;
- `late_braking`: the driver ignores the stop sign (speed mode 23) until it must brake at 5.5–7.5 m/s²
  (over 0.5 g) to stop, then we take over and brake at that constant deceleration;
- `short_stop`: SUMO halts the car 20–60 m before the line (a SUMO stop on the route).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from sumo_net.env import DEFAULT_SCENARIO, StopSignEnv
from sumo_net.ranges import MS_TO_KMH
from sumo_net.rollout import Case, RolloutPool, case_seeds
from sumo_net.scenario import Scenario
from sumo_net.trajectory import Trajectory

STYLE_PREFIX = "style_"
"""vType ids `style_<name>` in a scenario's route file are its driving styles."""

DRAW_PREFIX = "draw."
"""A style's `<param key="draw.ATTR" value="LO HI"/>` draws ATTR uniformly per episode."""

EGO_ATTRIBUTES = ("vClass", "length", "width", "mass", "maxSpeed", "emergencyDecel")
"""Attributes of the ego's own vType that the driver's vType keeps (the car stays the car)."""

BAD_KINDS = ("speeding", "late_braking", "short_stop")
SPEEDING_FACTOR = (1.10, 1.20)
LATE_BRAKING_DECEL = (5.5, 7.5)
"""m/s²: over 0.5 g (4.9 m/s²)."""
LATE_BRAKING_TARGET = (1.0, 3.0)
"""d_stop (m) the late braking aims to stop at."""
SHORT_STOP_DISTANCE = (20.0, 60.0)
"""m before the line."""
ROAD_STREAM = 1
"""The random stream (after the seed) that spreads a plan's episodes over its roads."""
MIXED_STREAM = 2
"""The random stream (after the seed) of a mixed plan's drivers and episodes."""
REFERENCE_STREAM = 3
"""The random stream (after the seed) of the drivers drawn to drive a benchmark's cases as a style's
population (bench/reward_test_roads.py's `drawn` reference), apart from every demonstration's draws."""
SPEED_MODE_IGNORE_STOP = 23
"""libsumo speed mode 31 without bit 3 (right of way at intersections): the driver runs the stop."""


@dataclass(frozen=True)
class ExpertEpisode:
    """One demonstration to generate: a case, the driver's vType attributes and its bad kind."""

    case: Case
    style: str
    driver: dict[str, str]
    bad_kind: str = ""
    bad_value: float = 0.0
    """The drawn number of the bad kind: braking deceleration (m/s²) or halt distance (m)."""
    late_target: float = 0.0
    road: int = 0
    """Index of the episode's road among the plan's scenario folders."""
    driver_id: str = "0"
    """Who drives (`irl.demos.dataset.DRIVER_ID`): `<seed>-<n>`, the plan's n-th draw of a driver."""


def styles(scenario: Scenario) -> dict[str, dict[str, str]]:
    """The scenario's style presets: name → vType attributes (including `draw.*` ranges)."""
    return {
        key[len(STYLE_PREFIX) :]: attrs
        for key, attrs in scenario.vtypes.items()
        if key.startswith(STYLE_PREFIX)
    }


def draw_ranges(scenario: Scenario, style: str) -> dict[str, tuple[float, float]]:
    """The preset's per-episode draws: attribute → (lo, hi), from its `draw.*` params."""
    params = scenario.vtype_params.get(STYLE_PREFIX + style, {})
    ranges = {}
    for key, value in params.items():
        if key.startswith(DRAW_PREFIX):
            lo, hi = (float(x) for x in value.split())
            ranges[key[len(DRAW_PREFIX) :]] = (lo, hi)
    return ranges


def draw_driver(scenario: Scenario, style: str, rng: np.random.Generator) -> dict[str, str]:
    """The driver's vType attributes for one episode: the ego's car, the style's preset, drawn ranges."""
    return style_on(scenario, style, draw_style(scenario, style, rng))


def draw_style(scenario: Scenario, style: str, rng: np.random.Generator) -> dict[str, str]:
    """One draw of the style's `draw.*` ranges: attribute → value (a driver's own parameters)."""
    if style not in styles(scenario):
        raise KeyError(style)
    return {
        attribute: f"{rng.uniform(lo, hi):.4f}"
        for attribute, (lo, hi) in sorted(draw_ranges(scenario, style).items())
    }


def style_on(scenario: Scenario, style: str, drawn: dict[str, str]) -> dict[str, str]:
    """The vType attributes of a driver of `style` whose draws are `drawn`, in the scenario's car."""
    ego_type = scenario.vtypes[scenario.ego_type]
    driver = {k: ego_type[k] for k in EGO_ATTRIBUTES if k in ego_type}
    driver.update({k: v for k, v in styles(scenario)[style].items() if k != "id"})
    driver.update(drawn)
    return driver


def plan_episodes(
    scenario_path: str | Sequence[str],
    style: str,
    episodes: int,
    bad: int,
    speeds_kmh: tuple[float, float],
    seed: int,
) -> list[ExpertEpisode]:
    """Every episode's draws, made here from `seed` (so they do not depend on the workers).

    `scenario_path`: one scenario folder, or several: each episode then drives the road
    `road_draws` gives it (`ExpertEpisode.road`, an index into them), its driver and its speeding
    start drawn on that road. One road draws nothing more, so a one-road plan is as it always was."""
    paths = [scenario_path] if isinstance(scenario_path, str) else [str(p) for p in scenario_path]
    scenarios = [Scenario.load(path) for path in paths]
    roads = road_draws(episodes, len(paths), seed)
    rng = np.random.default_rng(seed)
    kinds = [BAD_KINDS[i % len(BAD_KINDS)] for i in range(bad)] + [""] * (episodes - bad)
    kinds = list(rng.permutation(np.array(kinds, dtype=object)))
    plan = []
    for number, (kind, road) in enumerate(zip(kinds, roads, strict=True)):
        scenario = scenarios[road]
        v0 = _start_speed(rng, speeds_kmh)
        driver = draw_driver(scenario, style, rng)
        plan.append(
            _episode(scenario, paths[road], rng, seed, number, v0, (style, driver), kind, int(road))
        )
    return plan


def plan_mixed(
    scenario_path: str | Sequence[str],
    style_names: Sequence[str],
    drivers: int,
    episodes: int,
    bad: int,
    speeds_kmh: tuple[float, float],
    seed: int,
) -> list[ExpertEpisode]:
    """A mixed set's episodes: `drivers` drivers of each style of `style_names`, `episodes` each.

    Each driver is one draw of its style's parameters (`draw_style`, on the first road), kept over
    all its episodes; on several roads each episode drives the road `road_draws` gives it, in that
    road's car. Driver n (in style order) has id `<seed>-<n>`; `bad` episodes of the whole set are
    deliberately bad, as in `plan_episodes`. Draws come from the stream `MIXED_STREAM` of `seed`."""
    paths = [scenario_path] if isinstance(scenario_path, str) else [str(p) for p in scenario_path]
    scenarios = [Scenario.load(path) for path in paths]
    total = len(style_names) * drivers * episodes
    roads = road_draws(total, len(paths), seed)
    rng = np.random.default_rng([seed, MIXED_STREAM])
    kinds = [BAD_KINDS[i % len(BAD_KINDS)] for i in range(bad)] + [""] * (total - bad)
    kinds = list(rng.permutation(np.array(kinds, dtype=object)))
    people = [
        (style, draw_style(scenarios[0], style, rng)) for style in style_names for _ in range(drivers)
    ]
    plan = []
    for number, (kind, road) in enumerate(zip(kinds, roads, strict=True)):
        person = number // episodes
        style, drawn = people[person]
        v0 = _start_speed(rng, speeds_kmh)
        driver = style_on(scenarios[road], style, drawn)
        episode = _episode(
            scenarios[road], paths[road], rng, seed, number, v0, (style, driver), kind, int(road)
        )
        plan.append(replace(episode, driver_id=f"{seed}-{person}"))
    return plan


def _start_speed(rng: np.random.Generator, speeds_kmh: tuple[float, float]) -> float:
    """A start speed (m/s) drawn uniformly from `speeds_kmh` (km/h); a fixed one draws nothing."""
    low, high = speeds_kmh
    return (rng.uniform(low, high) if low != high else low) / MS_TO_KMH


def _episode(
    scenario: Scenario,
    path: str,
    rng: np.random.Generator,
    seed: int,
    number: int,
    v0: float,
    driven_by: tuple[str, dict[str, str]],
    kind: str,
    road: int,
) -> ExpertEpisode:
    """Episode `number` of a plan: its bad kind's draws made on `driven_by` = (style, vType
    attributes, copied), the case's seed from the plan's `seed`; it is its own driver, `<seed>-<n>`
    (a mixed plan then names the driver it shares)."""
    style, driver = driven_by[0], dict(driven_by[1])
    value, target = 0.0, 0.0
    if kind == "speeding":
        factor = rng.uniform(*SPEEDING_FACTOR)
        driver["speedFactor"] = f"{factor:.4f}"
        v0 = factor * scenario.limit_at(0.0)  # already speeding: the whole cruise is 10–20 % over
    elif kind == "late_braking":
        value, target = rng.uniform(*LATE_BRAKING_DECEL), rng.uniform(*LATE_BRAKING_TARGET)
    elif kind == "short_stop":
        value = rng.uniform(*SHORT_STOP_DISTANCE)
    case = Case(initial_speed=float(v0), seed=int(seed * 100_003 + number), scenario=path)
    return ExpertEpisode(
        case, style, driver, kind, float(value), float(target), road, f"{seed}-{number}"
    )


def road_draws(episodes: int, roads: int, seed: int) -> np.ndarray:
    """The road (index) of each of `episodes` episodes over `roads` roads: each road an equal share
    (±1) in an order shuffled by `seed` (a stream of its own, apart from the episodes' draws)."""
    if roads == 1:
        return np.zeros(episodes, dtype=int)
    return np.random.default_rng([seed, ROAD_STREAM]).permutation(np.arange(episodes) % roads)


def run_expert_episode(env: StopSignEnv, episode: ExpertEpisode) -> Trajectory:
    """SUMO drives one episode; the pedal is the inverse dynamics of its applied acceleration."""
    env_seed, _ = case_seeds(episode.case)
    options = {
        "initial_speed": episode.case.initial_speed,
        "scenario": episode.case.scenario or DEFAULT_SCENARIO,
        "driver": episode.driver,
    }
    if episode.bad_kind == "late_braking":
        options["speed_mode"] = SPEED_MODE_IGNORE_STOP
    _, info = env.reset(seed=env_seed, options=options)
    if episode.bad_kind == "short_stop":
        env.halt_at(episode.bad_value)
    states = [env.state_values]
    pedals: list[float] = []
    idle = np.zeros(1, dtype=np.float32)
    late_braking = False
    while True:
        action = idle
        if episode.bad_kind == "late_braking":
            v, d_stop = env.state_values[1], env.state_values[3]
            gap = d_stop - episode.late_target - v * env.step_length
            if not late_braking and gap <= v * v / (2 * episode.bad_value):
                env.take_over()
                late_braking = True
            if late_braking:
                action = np.array([env.dynamics.pedal(-episode.bad_value, v)], dtype=np.float32)
        _, _, terminated, truncated, info = env.step(action)
        pedals.append(float(info.get("pedal", action[0])))
        states.append(env.state_values)
        if terminated or truncated:
            break
    return Trajectory.from_steps(
        states,
        pedals,
        info,
        {"style": episode.style, "bad_kind": episode.bad_kind, **episode.case.as_dict()},
    )


def generate(
    plan: Sequence[ExpertEpisode], pool: RolloutPool, progress: str | None = "demos"
) -> list[Trajectory]:
    """Run every planned episode on the pool's workers; trajectories in plan order."""
    return pool.map(run_expert_episode, list(plan), progress=progress)


def clip_rate(trajectories: Sequence[Trajectory]) -> float:
    """Share of recorded pedals at ±1: where SUMO's acceleration was at or beyond the car's limits."""
    pedals = np.concatenate([t.pedal for t in trajectories]) if trajectories else np.zeros(0)
    return float(np.mean(np.abs(pedals) >= 1.0)) if pedals.size else 0.0
