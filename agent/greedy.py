"""DDPG's greedy evaluation after each round of training episodes, every start at once.

After every round (`agent.ddpg_vector`) `agent.ddpg` runs the actor without noise from the departure
at each greedy start speed, as one batch of egos in the training's own simulation (its log's
`greedy_*` columns, and what decides when training is solved). A greedy run depends only on the
actor's weights and on the round (its seed and road); each ego drives as the single env would.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.actor import Layers, actor_forward_batch
from agent.ddpg_inputs import DEFAULT_INPUTS, DDPGInputs
from agent.ego_reward import RewardedEgos
from irl.reward import Reward
from sumo_net.env import DEFAULT_SCENARIO
from sumo_net.trajectory import Trajectory, success
from sumo_net.vector_env import StopSignVectorEnv


@dataclass(frozen=True)
class GreedySettings:
    """What a greedy run needs of `agent.ddpg.DDPGConfig` (its fields of the same names)."""

    seed: int
    speeds: tuple[float, ...]
    """Start speeds (m/s), each from the departure."""
    gamma: float
    scenario: str | tuple[str, ...] | None
    every_road: bool = False
    """False: a check drives one road, the roads in turn (`episode_road`); True: every road from every
    start at once, so that checks compare the same cases (`DDPGConfig.greedy_roads`)."""
    inputs: DDPGInputs = DEFAULT_INPUTS
    """The actor's input map (`DDPGConfig.inputs`)."""

    def cases(self) -> int:
        """Greedy runs per check: the starts, times the roads with `every_road`."""
        roads = len(self.scenario) if isinstance(self.scenario, tuple) and self.every_road else 1
        return roads * len(self.speeds)


def episode_road(seed: int, episode: int, stream: str, roads: int) -> int:
    """The road (index) of one episode's training (`train`: drawn uniformly from its own stream of
    `seed` and the episode) or greedy run (`greedy`: the roads in turn, so that a streak of greedy
    successes spans them). One road: 0, drawing nothing."""
    if roads == 1:
        return 0
    if stream == "greedy":
        return (episode - 1) % roads
    return int(np.random.default_rng([seed, episode, 2]).integers(roads))


SEED_STREAMS = {"train": 0, "greedy": 1, "validation": 3}
"""The last entry of each kind of run's seed, [seed, episode, stream] (2 draws a training episode's
road, `episode_road`): training, greedy checks and `agent.ddpg_keep`'s validation."""


def episode_seed(seed: int, episode: int, stream: str) -> int:
    """The env's reset seed for one episode's run of `stream` (`SEED_STREAMS`)."""
    sequence = np.random.SeedSequence([seed, episode, SEED_STREAMS[stream]])
    return int(sequence.generate_state(1)[0])


def float64_layers(layers: Layers) -> Layers:
    """Float64 copies of an actor's layers: numpy upcasts float32 weights in every `actor_forward`
    (the same numbers), so a run with fixed weights converts them once."""
    return [(w.astype(np.float64), b.astype(np.float64)) for w, b in layers]


def greedy_batch(
    egos: RewardedEgos, layers: Layers, settings: GreedySettings, episode: int, first: int
) -> dict[str, Any]:
    """Run the actor (`layers`, float64) without noise from the departure at each of `speeds` at once,
    on egos `first`, `first + 1`, … of the vector env, on the episode's greedy road (`episode_road`);
    its log columns (`agent.ddpg.LOG_COLUMNS`).

    With several starts the run succeeds when every start does, `greedy_return` is their mean, the
    other columns are the worst start's (the failed one, else the one, of lowest return), and
    `greedy_start_success` holds each start's verdict ("S" or "F", in `speeds` order): the actor kept
    is the best over all of them, and the stop rule can follow each start (`agent.ddpg.solved`)."""
    runs = _greedy_starts(egos, layers, settings, episode, first)
    worst = min(runs, key=lambda run: (run["greedy_success"], run["greedy_return"]))
    successes = sum(run["greedy_success"] for run in runs)
    return worst | {
        "greedy_steps": sum(run["greedy_steps"] for run in runs),
        "greedy_return": float(np.mean([run["greedy_return"] for run in runs])),
        "greedy_success": successes == len(runs),
        "greedy_successes": successes,
        "greedy_start_success": "".join("S" if run["greedy_success"] else "F" for run in runs),
    }


def _greedy_starts(
    egos: RewardedEgos, layers: Layers, settings: GreedySettings, episode: int, first: int
) -> list[dict[str, Any]]:
    """The greedy runs from each start speed (m/s) on the check's road, or on every road (road-major),
    egos `first`… at once; each run's columns."""
    count, per_road = settings.cases(), len(settings.speeds)
    road = (
        np.arange(count) // per_road
        if settings.every_road
        else np.full(count, episode_road(settings.seed, episode, "greedy", len(egos.env.roads)))
    )
    speeds = np.tile(settings.speeds, count // per_road)
    seed = episode_seed(settings.seed, episode, "greedy")
    owner = np.zeros(count, np.int64)
    return drive_greedy(egos, [layers], owner, road, speeds, seed, settings, first)


def drive_greedy(
    egos: RewardedEgos,
    actors: list[Layers],
    owner: np.ndarray,
    road: np.ndarray,
    speeds: np.ndarray,
    seed: int,
    settings: GreedySettings,
    first: int = 0,
) -> list[dict[str, Any]]:
    """Drive egos `first`, `first + 1`, … at once without noise, ego `first + j` by the actor
    `actors[owner[j]]` (float64 layers) from the departure of road `road[j]` at `speeds[j]` (m/s), every
    one reset with SUMO seed `seed` (returns at `settings.gamma`, inputs `settings.inputs`); each run's
    columns (`_verdict`), in the egos' order. The actors act on all their egos as one batch
    (`actor_forward_batch`, each row exactly `actor_forward`'s)."""
    n, count = egos.env.num_envs, len(owner)
    index = np.arange(first, first + count)
    mask, all_roads, all_speeds = np.zeros(n, dtype=bool), np.zeros(n, np.int64), np.full(n, speeds[0])
    mask[index], all_roads[index], all_speeds[index] = True, road, speeds
    options = {"initial_speed": all_speeds, "start_position": np.nan, "road": all_roads}
    obs, info = egos.reset(mask, [seed if m else None for m in mask], options)
    states = [[info["state"][i].copy()] for i in index.tolist()]
    pedals: list[list[float]] = [[] for _ in range(count)]
    returns, discount, ends = np.zeros(count), 1.0, {}
    actions = np.zeros((n, 1), dtype=np.float32)
    running = np.arange(count)
    while running.size:
        for k, layers in enumerate(actors):
            mine = running[owner[running] == k]
            if mine.size:
                pedal = actor_forward_batch(layers, settings.inputs(obs[first + mine]))
                actions[first + mine, 0] = pedal
                for j, p in zip(mine.tolist(), pedal.tolist(), strict=True):
                    pedals[j].append(p)
        obs, rewards, terminated, truncated, info = egos.step(actions, first + running)
        returns[running] += discount * rewards[first + running]
        for j in running.tolist():
            states[j].append(info["state"][first + j].copy())
        done = terminated[first + running] | truncated[first + running]
        for j in running[done].tolist():
            ends[j] = (str(info["outcome"][first + j]), float(info["d_final"][first + j]))
        discount *= settings.gamma
        running = running[~done]
    return [
        _verdict(states[j], pedals[j], float(returns[j]), ends[j], int(road[j])) for j in range(count)
    ]


def _verdict(
    states: list[np.ndarray], pedals: list[float], ret: float, end: tuple[str, float], road: int
) -> dict[str, Any]:
    """One greedy run's columns from its states (T + 1 rows of 7), pedals (T,), return and end."""
    outcome, d_final = end
    verdict = success(Trajectory(np.array(states), np.array(pedals), outcome, d_final))
    return {
        "greedy_steps": len(pedals),
        "greedy_return": float(ret),
        "greedy_outcome": outcome,
        "greedy_stop_distance": d_final,
        "greedy_success": bool(verdict.success),
        "greedy_peak_acceleration": verdict.peak_abs_acceleration,
        "greedy_overspeed": verdict.overspeed,
        "greedy_road": road,
    }


def rewarded_egos(settings: GreedySettings, reward: Reward, egos: int) -> RewardedEgos:
    """The vector env DDPG trains and evaluates in: `egos` egos on its roads (autoreset disabled),
    each with r = ωᵀϕ(s) at its γ."""
    env = StopSignVectorEnv(egos, settings.scenario or DEFAULT_SCENARIO, autoreset_mode="Disabled")
    return RewardedEgos(env, reward, settings.gamma)
