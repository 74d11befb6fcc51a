"""DDPG's egos on the vector env: one round of noisy training episodes, then the greedy batch.

`agent.ddpg` collects on `sumo_net.vector_env.StopSignVectorEnv` (autoreset disabled) as SB3 and
CleanRL do with `n_envs`: a round starts `n_envs` training episodes at once, each ego with its own
road, start, reset seed and noise stream (`agent.noise.GaussianPedalNoise` with the ego's generator),
all writing n-step transitions into the one replay memory in ego order. After every `train_freq`
vector steps, once learning has started, `gradient_steps` updates run (−1: as many as env steps were
collected since the last ones; SB3's meaning), each decaying σ once (Algorithm 1). An ego whose
episode ended idles (no car, no transitions) until the round's last one ends. The greedy checks then
run from every start speed at once on further egos of the same simulation (`greedy_batch`).

The reward of each ego is `irl.reward.WeightedReward`'s, the one of the single env (each ego's step is
fed through an `EgoSlot`), and the vector env moves each ego as the single env would: with
`n_envs = 1`, `train_freq = 1` and `gradient_steps = 1` a round is the single env's episode with an
update after every step, number for number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from agent.actor import Layers, actor_forward, actor_forward_batch
from agent.ego_reward import RewardedEgos
from agent.greedy import episode_road, episode_seed

if TYPE_CHECKING:
    from agent.ddpg import DDPGConfig, TrainingState


@dataclass
class EgoEpisode:
    """One ego's training episode as it runs: its inputs x(s) (`agent.ddpg_inputs`), return, steps,
    and how it ended."""

    episode: int
    road: int
    phi: list[float]
    writer: Any
    start: tuple[float, float]
    """(d_stop m, v m/s) at its start."""
    ego: int
    """Its index in the vector env."""
    ret: float = 0.0
    discount: float = 1.0
    steps: int = 0
    end: tuple[str, float] = ("", math.nan)
    """(outcome, final d_stop m) once it ended."""
    done: bool = field(default=False)


def _start_round(
    run: TrainingState, egos: RewardedEgos, config: DDPGConfig, episodes: list[int]
) -> list[EgoEpisode]:
    """Reset egos 0.. for these training episodes: each its road (`episode_road`), start
    (`training_start`, drawn in ego order from the start stream) and reset seed (`episode_seed`)."""
    from agent.ddpg import NStepWriter, training_start

    n, roads = egos.env.num_envs, egos.env.roads
    mask, seeds = np.zeros(n, dtype=bool), [None] * n
    speeds, positions = np.full(n, config.initial_speed), np.full(n, np.nan)
    road_of = np.zeros(n, dtype=np.int64)
    for i, episode in enumerate(episodes):
        road = episode_road(config.seed, episode, "train", len(roads))
        start = training_start(config, roads[road].scenario, run.start_rng)
        mask[i], seeds[i] = True, episode_seed(config.seed, episode, "train")
        road_of[i], speeds[i] = road, start["initial_speed"]
        if start["start_position"] is not None:
            positions[i] = start["start_position"]
    options = {"initial_speed": speeds, "start_position": positions, "road": road_of}
    obs, info = egos.reset(mask, seeds, options)
    return [
        EgoEpisode(
            episode,
            int(road_of[i]),
            config.input_map.single(obs[i]),
            NStepWriter(run.memory, config.n_step, config.gamma),
            (float(info["state"][i, 3]), float(info["state"][i, 1])),
            i,
        )
        for i, episode in enumerate(episodes)
    ]


def training_round(
    run: TrainingState, egos: RewardedEgos, layers: Layers, config: DDPGConfig, episodes: list[int]
) -> dict[str, Any]:
    """Run these training episodes at once on egos 0.. with the round's updates; its log columns
    (`agent.ddpg.LOG_COLUMNS`: the first episode's start, outcome and road, the mean return, the
    steps of all, and `episodes`, how many ran)."""
    ego = _start_round(run, egos, config, episodes)
    actions = np.zeros((egos.env.num_envs, 1), dtype=np.float32)
    running = np.arange(len(ego))
    losses, since_update, vector_steps = [], 0, 0
    inputs = config.input_map
    while running.size:
        ids = running.tolist()
        means = _actor_means(layers, [ego[i].phi for i in ids])
        for i, mean in zip(ids, means, strict=True):
            actions[i, 0] = run.noise.sample(mean, run.noise_rngs[i])
        obs, rewards, terminated, truncated, info = egos.step(actions, running)
        for i in ids:
            _record(ego[i], float(actions[i, 0]), inputs.single(obs[i]), float(rewards[i]),
                    config.gamma, (bool(terminated[i]), bool(truncated[i])), info)  # fmt: skip
        vector_steps += 1
        learning = run.memory.size >= config.learning_starts
        since_update = since_update + running.size if learning else 0  # steps since learning began
        running = np.array([i for i in ids if not ego[i].done], dtype=np.int64)
        if learning and vector_steps % config.train_freq == 0:
            updates = since_update if config.gradient_steps == -1 else config.gradient_steps
            for _ in range(updates):
                losses.append(run.learner.update(run.memory.sample(run.batch_rng, config.batch_size)))
                run.noise.decay_step()
                for average in run.averages:
                    average.step()
            since_update = 0
    first = ego[0]
    return {
        "start_d_stop": first.start[0], "start_speed": first.start[1],
        "steps": sum(e.steps for e in ego),
        "return": float(np.mean([e.ret for e in ego])), "noise": run.noise.std,
        "critic_loss": sum(losses) / len(losses) if losses else math.nan,
        "outcome": first.end[0], "stop_distance": first.end[1], "road": first.road,
        "episodes": len(ego),
    }  # fmt: skip


def _actor_means(layers: Layers, phis: list[list[float]]) -> list[float]:
    """μ(x) of the running egos (M ≥ 1 rows of k inputs): one stacked forward pass for several egos, each
    row exactly `actor_forward`'s (`actor_forward_batch`), which it is for one ego (cheaper there)."""
    if len(phis) == 1:
        return [actor_forward(layers, phis[0])]
    return actor_forward_batch(layers, np.array(phis)).tolist()


def _record(
    ego: EgoEpisode,
    pedal: float,
    next_phi: list[float],
    reward: float,
    gamma: float,
    ends: tuple[bool, bool],
    info: dict[str, Any],
) -> None:
    """One step of an ego's episode (the inputs x(s′) of its new state): its n-step transition,
    return, and end."""
    terminated, truncated = ends
    ego.writer.add(ego.phi, pedal, reward, next_phi, terminated, truncated)
    ego.phi = next_phi
    ego.ret += ego.discount * reward
    ego.discount *= gamma
    ego.steps += 1
    if terminated or truncated:
        ego.done = True
        ego.end = (str(info["outcome"][ego.ego]), float(info["d_final"][ego.ego]))
