"""DDPG's greedy evaluation after each training episode.

After every training episode `agent.ddpg` runs the actor without noise from the departure at
`initial_speed` (its log's `greedy_*` columns, and what decides when training is solved). A greedy run
depends only on the actor's weights and on the episode (its seed and road).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.actor import Layers, actor_forward
from irl.policy_features import single_state_features
from irl.reward import Reward, WeightedReward
from sumo_net.env import DEFAULT_SCENARIO, StopSignEnv
from sumo_net.trajectory import Trajectory, success


@dataclass(frozen=True)
class GreedySettings:
    """What a greedy run needs of `agent.ddpg.DDPGConfig` (its fields of the same names)."""

    seed: int
    speeds: tuple[float, ...]
    """Start speeds (m/s), each from the departure."""
    gamma: float
    scenario: str | tuple[str, ...] | None


def episode_road(seed: int, episode: int, stream: str, roads: int) -> int:
    """The road (index) of one episode's training (`train`: drawn uniformly from its own stream of
    `seed` and the episode) or greedy run (`greedy`: the roads in turn, so that a streak of greedy
    successes spans them). One road: 0, drawing nothing."""
    if roads == 1:
        return 0
    if stream == "greedy":
        return (episode - 1) % roads
    return int(np.random.default_rng([seed, episode, 2]).integers(roads))


def episode_seed(seed: int, episode: int, stream: str) -> int:
    """The env's reset seed for one episode's training (`train`) or greedy (`greedy`) run."""
    sequence = np.random.SeedSequence([seed, episode, 0 if stream == "train" else 1])
    return int(sequence.generate_state(1)[0])


def float64_layers(layers: Layers) -> Layers:
    """Float64 copies of an actor's layers: numpy upcasts float32 weights in every `actor_forward`
    (the same numbers), so a run with fixed weights converts them once."""
    return [(w.astype(np.float64), b.astype(np.float64)) for w, b in layers]


def greedy_episode(
    env: WeightedReward, layers: Layers, settings: GreedySettings, episode: int
) -> dict[str, Any]:
    """Run the actor (`layers`, float64) without noise from the departure at each of `speeds` on the
    episode's greedy road (`episode_road`); its log columns (`agent.ddpg.LOG_COLUMNS`).

    With several starts the run succeeds when every start does, `greedy_return` is their mean, and the
    other columns are the worst start's (the failed one, else the one, of lowest return): the actor
    kept is the best over all of them, not over the one start training began at."""
    runs = [_greedy_start(env, layers, settings, episode, v0) for v0 in settings.speeds]
    worst = min(runs, key=lambda run: (run["greedy_success"], run["greedy_return"]))
    successes = sum(run["greedy_success"] for run in runs)
    return worst | {
        "greedy_return": float(np.mean([run["greedy_return"] for run in runs])),
        "greedy_success": successes == len(runs),
        "greedy_successes": successes,
    }


def _greedy_start(
    env: WeightedReward, layers: Layers, settings: GreedySettings, episode: int, v0: float
) -> dict[str, Any]:
    """One greedy run from the departure at `v0` (m/s); its columns."""
    base: StopSignEnv = env.unwrapped
    road = episode_road(settings.seed, episode, "greedy", len(base.roads))
    options = {"initial_speed": v0, "start_position": None, "road": road}
    obs, _ = env.reset(seed=episode_seed(settings.seed, episode, "greedy"), options=options)
    states, pedals = [base.state_values], []
    action = np.zeros(1, dtype=np.float32)
    ret, discount = 0.0, 1.0
    while True:
        pedal = actor_forward(layers, single_state_features(obs))
        action[0] = pedal
        obs, r, terminated, truncated, info = env.step(action)
        states.append(base.state_values)
        pedals.append(pedal)
        ret += discount * r
        discount *= settings.gamma
        if terminated or truncated:
            break
    verdict = success(Trajectory(np.array(states), np.array(pedals), info["outcome"], info["d_final"]))
    return {
        "greedy_steps": len(pedals),
        "greedy_return": ret,
        "greedy_outcome": info["outcome"],
        "greedy_stop_distance": float(info["d_final"]),
        "greedy_success": bool(verdict.success),
        "greedy_peak_acceleration": verdict.peak_abs_acceleration,
        "greedy_overspeed": verdict.overspeed,
        "greedy_road": road,
    }


def rewarded_env(settings: GreedySettings, reward: Reward) -> WeightedReward:
    """The env DDPG trains and evaluates in: its roads, with r = ωᵀϕ(s) at its γ."""
    return WeightedReward(StopSignEnv(settings.scenario or DEFAULT_SCENARIO), reward, settings.gamma)
