"""DDPG from scratch on the recovered reward r = ωᵀϕ(s): the paper's section IV-D, Table I, Algorithm 1.

Deep Deterministic Policy Gradient (Lillicrap et al., 2016) as the paper uses it: an actor μ(φ(s)) →
pedal and a critic Q(φ(s), a), small MLPs on the 9 policy features φ(s) of `irl.policy_features`; target
copies μ′, Q′ that follow by soft updates; a replay memory; by default one update per environment step
once learning has started (the paper's "online updates"), the steps collected by `n_envs` egos at once
on the vector env (`agent.ddpg_vector`; `train_freq`, `gradient_steps`):

    critic (eq. 7):  L = 1/N Σ_i (Q(s_i, a_i) − y_i)²
                     y_i = Σ_{k<n} γ^k r_{i+k} + γ^n (1 − terminated) Q′(s_{i+n}, μ′(s_{i+n}))
    actor (eq. 8):   ∇θ J ≈ 1/N Σ_i ∇_a Q(s_i, a)|_{a = μ(s_i)} ∇θ μ(s_i)      (ascent on Q(s, μ(s)))
    targets:         θ′ ← (1 − τ) θ′ + τ θ

Eq. 7 as printed bootstraps from Q′(s_{t+1}, a_t), a typo for Q′(s_{t+1}, μ′(s_{t+1}))
(docs/learners.md#eq-7s-typo). With n = 1 the target is the paper's. The reward comes from
`irl.reward.WeightedReward`: its terminal reward holds the terminal tail γ ωᵀϕ(s_T) + γ²/(1 − γ) ωᵀϕ_abs
(docs/reward.md#the-terminal-state-then-the-absorbing-state), so the bootstrap is zeroed at `terminated`
(at rest, or past the line) and kept at `truncated` (the time limit).

TD3's three mends (Fujimoto et al. 2018), options off by default: clipped double Q (`twin_critics`),
target policy smoothing (`target_noise`, `target_noise_clip`) and delayed actor and target updates
(`policy_delay`); their equations are in `agent.ddpg_update`.

Exploration (Algorithm 1, and what we changed): `agent.noise.GaussianPedalNoise`, a ~ clip(N(μ(s), σ),
−1, 1) with σ ×0.999 per step once learning has started.

- `exploration="paper"` is Algorithm 1 verbatim: σ₀ = 3 (its var = 3, numpy's scale), 1-step targets,
  learning once the memory is full. On our pedal it does not learn: clipped N(μ, 3) is nearly random ±1.
- The default, `exploration="small_noise_nstep"`, changes two numbers: σ₀ = 0.1 (the noisy episodes
  stay near the actor's own drive, so the memory fills with whole approaches) and 5-step targets.

The candidates, their results and why: `bench/ddpg_exploration.md`. On GIRL's recovered reward DDPG
needs GIRL's γ rather than Table I's (docs/learners.md#ddpg: the discount), so `make train` trains at
it.

Hyperparameters: Table I's γ and learning rates; the rest is ours and documented field by field in
`DDPGConfig`. Determinism: training in one vector env of this process, every episode reset with a
seed derived from the config's, numpy generators spawned from it (one noise stream per ego), torch on
one thread, so a seed and a config give one log, also across `resume` (the checkpoint holds networks,
optimisers, memory and generator states). When training stops: `agent.ddpg_stop`; which actor it keeps:
`DDPGConfig.keep` (the best greedy check's, or the best on a validation batch: `agent.ddpg_keep`).

Speed (one update per env step is most of the cost): the update runs on `agent.ddpg_fast`'s hand-written
passes and fused Adam step, bit for bit autograd's (`bench/ddpg_speed.py` measures it).
"""

from __future__ import annotations

import copy
import csv
import functools
import math
import time
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd
import torch
from torch import nn

from agent.actor import DDPGPolicy, Layers
from agent.ddpg_inputs import DEFAULT_INPUTS, INPUTS, DDPGInputs
from agent.ddpg_keep import KEEP_RULES, ActorAverage, Candidates, keep_by_validation
from agent.ddpg_stop import best_episode, finished, solved_check, stop_reason
from agent.ddpg_update import UPDATES, Learner
from agent.ddpg_vector import training_round
from agent.ego_reward import RewardedEgos
from agent.greedy import GreedySettings, float64_layers, greedy_batch, rewarded_egos
from agent.noise import NOISE_SIDES, GaussianPedalNoise
from irl.reward import Reward
from sumo_net.errors import InputError, check_known_keys
from sumo_net.files import atomic_write, write_json
from sumo_net.progress import progress_bar
from sumo_net.ranges import (
    FRACTION,
    GAMMA,
    HIDDEN_WIDTH,
    LEARNING_RATE,
    LENGTH_M,
    MEMORY_TRANSITIONS,
    MS_TO_KMH,
    PEDAL_NOISE,
    RATE,
    SEED,
    START_SPEED_MS,
    TRAINING_EPISODES,
    Range,
    workers_range,
)
from sumo_net.scenario import Scenario
from sumo_net.trajectory import fair_start

EXPLORATION: dict[str, dict[str, float | int]] = {
    "paper": {"noise_std": 3.0, "n_step": 1, "random_starts": 0.0},
    "small_noise": {"noise_std": 0.1, "n_step": 1, "random_starts": 0.0},
    "small_noise_nstep": {"noise_std": 0.1, "n_step": 5, "random_starts": 0.0},
}
"""Exploration presets: values of `noise_std`, `n_step` and `random_starts` where a config leaves None.

`paper` is Algorithm 1 verbatim; `small_noise` starts the noise at 0.1; `small_noise_nstep` also uses
5-step targets (the default; why: `bench/ddpg_exploration.md`).
"""

EXPLORATION_DEFAULT = "small_noise_nstep"

GREEDY_ROADS = ("turn", "every")
"""`DDPGConfig.greedy_roads`'s values."""

START_CAPS = ("stop", "fair")
"""`DDPGConfig.start_cap`'s values."""

EGOS = Range(1, 1024, "egos", integer=True)
"""DDPG's egos collecting at once (`n_envs`): one simulation holds them all."""

SMOOTHING_CLIP = Range(0.0, 2.0, open_low=True)
"""TD3's bound c on the target smoothing noise, on the pedal in [−1, 1]: beyond 2 it bounds nothing."""

KEEP_PER_ROAD = Range(1, 50, "actors", integer=True)
"""Candidate actors per greedy road (`keep = "validation"`): 50 × 12 roads × 72 cases are 43,200 greedy
episodes, hours."""

KEEP_WITHIN = Range(0, 10_000, "validation cases", integer=True)
"""How many validation successes below the most a kept actor may have (`keep_within`)."""

AVERAGE_FACTOR = Range(0.0, 1.0, open_low=True, open_high=True)
"""β of an average of the actor's weights (`actor_averages`): 1 would never leave the untrained actor,
0 is the actor itself."""

VALIDATION_STARTS = Range(1, 100, "starts", integer=True)
"""Validation start speeds per road (`keep = "validation"`)."""

POLICY_DELAY = Range(1, 100, "updates", integer=True)
"""Critic updates per actor update (TD3's delay, 2 in the paper)."""

GRADIENT_STEPS = Range(1, 10_000, "steps", integer=True)
"""DDPG's vector steps between updates (`train_freq`) and updates after them (`gradient_steps`,
which may also be −1)."""


@dataclass(frozen=True)
class DDPGConfig:
    """DDPG's hyperparameters: the paper's Table I where it gives them, the rest ours (SI units)."""

    gamma: float = 0.99
    """Discount factor γ (Table I). `make train` trains at GIRL's γ instead (`apprentice.pipeline`)."""
    actor_lr: float = 0.001
    """Adam's learning rate for the actor (Table I)."""
    critic_lr: float = 0.0003
    """Adam's learning rate for the critic (Table I)."""
    tau: float = 0.005
    """Soft target update rate τ (unstated in the paper; the common DDPG/TD3 value)."""
    batch_size: int = 64
    """Minibatch size N of eq. 7 (unstated; 64 keeps an update at ≈ 1 ms on one CPU thread)."""
    hidden: tuple[int, ...] = (64, 64)
    """Hidden layer widths of the actor and of the critic (ReLU; unstated in the paper)."""
    memory_size: int = 15_000
    """Replay memory capacity (transitions): the paper's "first 50 episodes" × ~300 steps (coasting from
    60 km/h reaches the stop line in ~290 steps), a FIFO ring."""
    learning_starts: int | None = None
    """Updates begin once the memory holds this many transitions (None: once it is full, our reading of
    Algorithm 1)."""
    exploration: str = EXPLORATION_DEFAULT
    """Exploration preset (`EXPLORATION`) that supplies the next three fields when they are None."""
    noise_std: float | None = None
    """σ₀ of the pedal noise, `agent.noise.GaussianPedalNoise` (Algorithm 1's var = 3, numpy's scale)."""
    n_step: int | None = None
    """Steps n of the critic's target: 1 is eq. 7; n > 1 is Σ_{k<n} γ^k r_k + γ^n Q′ (cut at the end)."""
    random_starts: float | None = None
    """Share of training episodes that start at a random point of the approach (`start_speeds`); the rest
    start at the scenario's departure at `initial_speed`. Greedy evaluations always start there."""
    noise_decay: float = 0.999
    """Factor on the noise per step once learning has started (Algorithm 1)."""
    noise_floor: float = 0.0
    """The least σ the decay reaches (pedal units, ≤ σ₀; `GaussianPedalNoise.floor`); 0: Algorithm 1,
    whose decay leaves only the random starts to explore late in training."""
    noise_side: str = "both"
    """`both` (Algorithm 1) or `throttle`, the noise never braking harder than the actor
    (`GaussianPedalNoise.side`)."""
    start_speeds: tuple[float, float] = (30.0 / MS_TO_KMH, 70.0 / MS_TO_KMH)
    """Range (m/s) of a random start's speed (the paper evaluates at 30–70 km/h), capped to speeds that
    can stop before the line at `start_deceleration`."""
    start_deceleration: float = 3.0
    """Deceleration (m/s²) with which a random start must be able to stop 2 m before the line."""
    start_cap: str = "stop"
    """What else caps a random start's speed (`START_CAPS`): `stop` nothing else; `fair` also
    `sumo_net.trajectory.fair_start` on the limits ahead of the start, the cap the evaluation's
    batches put on their starts (≤ 1.3 × the limit there, and a lower limit ahead within reach at
    2.5 m/s²), so that a start of up to 90 km/h never lies on a 30 km/h stretch."""
    start_margin: float = 10.0
    """Random starts lie between the departure and this distance (m) before the stop line."""
    max_episodes: int = 300
    """Training episodes at most (the paper's curves end near 200; `make train` must fit in minutes)."""
    lr_decay_from: float = 1.0
    """Share of `max_episodes` after which both learning rates fall linearly to 0 at `max_episodes`
    (`lr_scale`; ours, a polishing phase); 1: constant rates (Table I)."""
    success_streak: int = 20
    """Consecutive greedy checks each start must succeed in for the run to count as solved
    (`agent.ddpg_stop.solved`, `DDPGResult.solved_episode`)."""
    patience: int = 50
    """Once solved, training goes on until `patience` greedy checks bring no better greedy return among
    the all-start successes (or `max_episodes`); the policy is the actor of the best one. 0 stops at the
    streak. The first policy that solves crawls; more episodes approach the reward's exact optimum
    (`bench/reward_candidates.md`)."""
    checkpoint_every: int = 25
    """Greedy checks (log rows, rounds of `n_envs` episodes) between checkpoints (`ddpg.pt`); one is
    also written at the end."""
    initial_speed: float = 60.0 / MS_TO_KMH
    """Start speed (m/s) of training and greedy episodes: the paper trains at 60 km/h, the limit."""
    greedy_speeds: tuple[float, ...] = ()
    """Start speeds (m/s) of the greedy check after each round, each from the departure, run as one
    batch; empty: `initial_speed` alone. With several, the check succeeds when every start does and its
    return is their mean (`agent.greedy.greedy_batch`), so the solve and the actor kept (`patience`) are
    judged over all of them: kept on its 60 km/h runs alone, `make train`'s actor failed 6 of the
    batch's 45 seen cases, from 65–70 km/h."""
    greedy_roads: str = "turn"
    """Roads of each greedy check (`GREEDY_ROADS`): `turn` one, the roads in turn; `every` all of
    them from every start at once. Then the checks drive the same cases, so the actor kept is the one
    with the most successes (then the best mean return) rather than a success on an easy road (on
    configs/family_rules.toml's 12 roads the greedy return of a success ranges −0.33 to −0.42 by road),
    and the run is solved at the first check where every case succeeds (`agent.ddpg_stop`)."""
    keep: str = "greedy"
    """Which actor the run keeps (`agent.ddpg_keep.KEEP_RULES`): `greedy` that of the best greedy check
    (`patience`, `agent.ddpg_stop.best_episode`); `validation` the best, on a validation batch of the
    training roads after training, of each road's `keep_per_road` best greedy checks and the last actor
    (`agent.ddpg_keep`: most successes, then the best mean return). Training is the same either way."""
    keep_per_road: int = 2
    """With `keep = "validation"`: the candidate actors per greedy road, its best all-start greedy
    successes by mean greedy return (1 would have kept a worse actor on seed 2 of `make train`'s
    reward: 55 against 59 of 63 validation cases, bench/reward_roads.md)."""
    keep_within: int = 0
    """With `keep = "validation"`: the kept actor is the best mean validation return among the candidates
    within this many validation successes of the most (`agent.ddpg_keep.kept_row`); 0: the most
    successes, then the best return."""
    actor_averages: tuple[float, ...] = ()
    """With `keep = "validation"`: factors β of exponential moving averages of the actor's weights over
    the updates (`agent.ddpg_keep.ActorAverage`); each candidate's average at its check, and the last
    actor's at the end, join the candidates, one per β. Empty: none (training is the same either
    way)."""
    validation_starts: int = 6
    """With `keep = "validation"`: start speeds per road of the validation batch, drawn uniformly in
    `validation_speeds` from a seed stream of its own, each capped by
    `sumo_net.trajectory.fair_start_on`."""
    validation_speeds: tuple[float, float] = (30.0 / MS_TO_KMH, 90.0 / MS_TO_KMH)
    """Range (m/s) of the validation's start speeds: those of the family batch (30–90 km/h)."""
    scenario: str | tuple[str, ...] | None = None
    """Training road (folder or .sumocfg; None: `sumo_net.DEFAULT_SCENARIO`), or several: each training
    episode draws one (`episode_road`), the greedy evaluations take them in turn."""
    seed: int = 0
    """Seed of everything random: network initialisation, noise, minibatches, starts, SUMO."""
    torch_threads: int = 1
    """Torch CPU threads during training (1: deterministic and fastest for 64-wide networks)."""
    n_envs: int = 1
    """Egos that collect at once, each its own training episode, in one simulation of the vector env
    (`agent.ddpg_vector`): a round of `n_envs` episodes, then one greedy check (a log row). 1 (with
    `gradient_steps = 1`, Algorithm 1's one update per env step) is the single-env DDPG: 4 egos with 4
    updates learned `make train`'s reward in fewer env steps (`bench/ddpg_vector.md`), but on
    configs/family_rules.toml's reward they drive 75.7 / 87.8 % of the family batch's seen / unseen
    cases where one ego drives 92.9 / 91.9 % (`bench/reward_roads.md`, one seed each)."""
    train_freq: int = 1
    """Vector steps (each a step of every running ego) between updates (SB3's `train_freq`)."""
    gradient_steps: int = 1
    """Updates after every `train_freq` vector steps once learning has started; −1: as many as env
    steps were collected since the last ones (SB3's `gradient_steps`). `n_envs` updates per vector
    step are one per env step while every ego runs (Algorithm 1)."""
    twin_critics: bool = False
    """TD3's clipped double Q (Fujimoto et al. 2018): two critics, each regressed on
    y = R + d min(Q′_1(s′, ã), Q′_2(s′, ã)); the actor ascends Q_1 (`agent.ddpg_update`)."""
    target_noise: float = 0.0
    """σ̃ of TD3's target policy smoothing, ã = clip(μ′(s′) + clip(ε, −c, c), −1, 1), ε ~ N(0, σ̃²),
    on the pedal; 0: ã = μ′(s′), eq. 7 (TD3's σ̃ is 0.2 on actions in [−1, 1], as our pedal)."""
    target_noise_clip: float = 0.5
    """c, the bound on the smoothing noise ε (TD3's 0.5); used only where `target_noise` > 0."""
    policy_delay: int = 1
    """Critic steps per actor step and soft target update (TD3's delayed updates: 2); 1 is DDPG."""
    inputs: str = "policy"
    """The actor's and critic's inputs x(s) (`agent.ddpg_inputs.INPUTS`): `policy` the 9 policy features
    φ(s); `policy+limit` φ with the kinematic deceleration to the next lower limit; `policy+rules` also
    v / v_lim and d_stop. Neither is `make train`'s: on seeds 0–2 `policy+limit` drives 91.9 / 96.8 %
    seen / unseen, 4.6 % below the optimum's return, against φ's 94.8 / 95.9 %, 6.5 % (seed 0 alone
    4.0 % against 3.1 %: bench/reward_roads.md, "DDPG on the inputs of the rules")."""
    update: str = "fast"
    """The update's code (`agent.ddpg_update.UPDATES`): `fast` (`agent.ddpg_fast`, private torch ops,
    falling back by itself where they fail) or `autograd` (the readable reference); the same numbers."""

    def __post_init__(self) -> None:
        if self.exploration not in EXPLORATION:
            raise InputError(
                f"unknown DDPG exploration {self.exploration!r} (choose from {', '.join(EXPLORATION)})"
            )
        for name, value in EXPLORATION[self.exploration].items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        object.__setattr__(self, "hidden", tuple(int(h) for h in self.hidden))
        object.__setattr__(self, "start_speeds", tuple(float(v) for v in self.start_speeds))
        object.__setattr__(self, "greedy_speeds", tuple(float(v) for v in self.greedy_speeds))
        object.__setattr__(self, "validation_speeds", tuple(float(v) for v in self.validation_speeds))
        object.__setattr__(self, "actor_averages", tuple(self.actor_averages))
        if isinstance(self.scenario, str | Path):
            object.__setattr__(self, "scenario", str(self.scenario))
        elif self.scenario is not None:
            object.__setattr__(self, "scenario", tuple(str(road) for road in self.scenario))
        if self.learning_starts is None:
            object.__setattr__(self, "learning_starts", self.memory_size)
        if not isinstance(self.twin_critics, bool):
            raise InputError(f"DDPG twin_critics must be true or false, got {self.twin_critics!r}")
        if self.inputs not in INPUTS:
            raise InputError(f"DDPG inputs must be one of {', '.join(INPUTS)}, got {self.inputs!r}")
        if self.update not in UPDATES:
            raise InputError(f"DDPG update must be one of {', '.join(UPDATES)}, got {self.update!r}")
        if self.gradient_steps != -1:
            GRADIENT_STEPS.check("DDPG gradient_steps", self.gradient_steps)
        if self.greedy_roads not in GREEDY_ROADS:
            raise InputError(f"DDPG greedy_roads must be one of {', '.join(GREEDY_ROADS)}")
        self._check_keep()
        if self.start_cap not in START_CAPS:
            raise InputError(f"DDPG start_cap must be one of {', '.join(START_CAPS)}")
        if self.noise_side not in NOISE_SIDES:
            raise InputError(f"DDPG noise_side must be one of {', '.join(NOISE_SIDES)}")
        self._check_ranges()
        if not self.batch_size <= self.learning_starts <= self.memory_size:
            raise InputError("DDPG needs batch_size ≤ learning_starts ≤ memory_size")
        if self.noise_floor > self.noise_std:
            raise InputError(f"DDPG noise_floor must be ≤ noise_std ({self.noise_std:g})")
        if self.n_step < 1:
            raise InputError(f"DDPG n_step must be ≥ 1, got {self.n_step}")
        if self.start_margin <= 2.0:
            raise InputError(f"DDPG start_margin must be above 2 m, got {self.start_margin:g}")

    def _check_ranges(self) -> None:
        """Every number in its range (`sumo_net.ranges`), when the config is read: `max_episodes = 0`
        saved an untrained actor as the result."""
        checks = {
            "gamma": GAMMA,
            "actor_lr": LEARNING_RATE,
            "critic_lr": LEARNING_RATE,
            "tau": RATE,
            "noise_decay": RATE,
            "batch_size": MEMORY_TRANSITIONS,
            "memory_size": MEMORY_TRANSITIONS,
            "learning_starts": MEMORY_TRANSITIONS,
            "noise_std": PEDAL_NOISE,
            "noise_floor": PEDAL_NOISE,
            "random_starts": FRACTION,
            "lr_decay_from": FRACTION,
            "max_episodes": TRAINING_EPISODES,
            "success_streak": TRAINING_EPISODES,
            "checkpoint_every": TRAINING_EPISODES,
            "patience": Range(0, TRAINING_EPISODES.high, "episodes", integer=True),
            "start_margin": LENGTH_M,
            "initial_speed": START_SPEED_MS,
            "seed": SEED,
            "torch_threads": workers_range(least=1),
            "n_envs": EGOS,
            "train_freq": GRADIENT_STEPS,
            "target_noise": PEDAL_NOISE,
            "target_noise_clip": SMOOTHING_CLIP,
            "policy_delay": POLICY_DELAY,
        }
        for key, allowed in checks.items():
            allowed.check(f"DDPG {key}", getattr(self, key))
        HIDDEN_WIDTH.check_all("DDPG hidden", self.hidden)
        START_SPEED_MS.check_all("DDPG start_speeds", self.start_speeds)
        START_SPEED_MS.check_all("DDPG greedy_speeds", self.greedy_speeds)

    def _check_keep(self) -> None:
        """`keep` and its keys: a known rule; validation with the roads in turn (checks of every road
        already compare every road), on a range of two speeds."""
        if self.keep not in KEEP_RULES:
            raise InputError(f"DDPG keep must be one of {', '.join(KEEP_RULES)}, got {self.keep!r}")
        if self.keep == "validation" and self.greedy_roads == "every":
            raise InputError('DDPG keep = "validation" needs greedy_roads = "turn"')
        KEEP_PER_ROAD.check("DDPG keep_per_road", self.keep_per_road)
        KEEP_WITHIN.check("DDPG keep_within", self.keep_within)
        VALIDATION_STARTS.check("DDPG validation_starts", self.validation_starts)
        AVERAGE_FACTOR.check_all("DDPG actor_averages", self.actor_averages)
        if self.actor_averages and self.keep != "validation":
            raise InputError('DDPG actor_averages needs keep = "validation"')
        START_SPEED_MS.check_all("DDPG validation_speeds", self.validation_speeds)
        low, high = self.validation_speeds
        if low > high:
            raise InputError(f"DDPG validation_speeds must be [low, high], got [{low:g}, {high:g}]")

    @property
    def every_road(self) -> bool:
        """Whether each greedy check drives every road (`greedy_roads = "every"`), so that a check short
        of a success everywhere may be kept (`agent.ddpg_stop.best_episode`)."""
        return self.greedy_roads == "every"

    @functools.cached_property
    def input_map(self) -> DDPGInputs:
        """The networks' input map x(s) (`inputs`), made once: the training loop reads it per step."""
        return DDPGInputs(self.inputs)

    def greedy_settings(self) -> GreedySettings:
        """What the greedy evaluations need (`agent.greedy`)."""
        speeds = self.greedy_speeds or (self.initial_speed,)
        return GreedySettings(
            self.seed, speeds, self.gamma, self.scenario, self.every_road, self.input_map
        )

    def as_dict(self) -> dict[str, Any]:
        """The resolved fields as a plain dict (`config.json`)."""
        return asdict(self)

    @staticmethod
    def from_dict(values: dict[str, Any]) -> DDPGConfig:
        """A config from a mapping of field names (`config.json`'s `ddpg`); InputError if unknown."""
        check_known_keys(values, [f.name for f in fields(DDPGConfig)], "DDPG config key(s)")
        return DDPGConfig(**values)


def linear_layers(actor: nn.Sequential) -> Layers:
    """Numpy views (no copies) of the actor's parameters: they follow the optimiser's in-place steps."""
    return [
        (m.weight.detach().numpy(), m.bias.detach().numpy()) for m in actor if isinstance(m, nn.Linear)
    ]


class ReplayMemory:
    """A FIFO ring of transitions (x(s), a, R, x(s′), discount), preallocated numpy arrays: x the
    networks' `width` inputs (`agent.ddpg_inputs`).

    R is the n-step reward sum and `discount` the factor on Q′(s′, μ′(s′)) in the target: γ^n, or 0
    when the episode terminated within the n steps.
    """

    COLUMNS = ("obs", "action", "reward", "next_obs", "discount")

    def __init__(self, capacity: int, width: int = DEFAULT_INPUTS.width) -> None:
        self.capacity = capacity
        self.obs = np.zeros((capacity, width), dtype=np.float32)
        self.action = np.zeros((capacity, 1), dtype=np.float32)
        self.reward = np.zeros((capacity, 1), dtype=np.float32)
        self.next_obs = np.zeros((capacity, width), dtype=np.float32)
        self.discount = np.zeros((capacity, 1), dtype=np.float32)
        self.size = 0
        self.index = 0
        self._batch: list[tuple[np.ndarray, torch.Tensor]] | None = None
        """`sample`'s buffers: (N, width) arrays and the tensors that share their memory."""

    @classmethod
    def of_noise(cls, size: int, seed: int) -> ReplayMemory:
        """A full memory of `size` standard normal transitions: the update's input where only its cost
        or its arithmetic matters (`bench/ddpg_speed.py`, the fast path against the reference)."""
        memory = cls(size)
        rng = np.random.default_rng(seed)
        for name in cls.COLUMNS:
            column = getattr(memory, name)
            column[:] = rng.standard_normal(column.shape).astype(np.float32)
        memory.size = size
        return memory

    def add(
        self, obs: list[float], action: float, reward: float, next_obs: list[float], discount: float
    ) -> None:
        i = self.index
        self.obs[i] = obs
        self.action[i, 0] = action
        self.reward[i, 0] = reward
        self.next_obs[i] = next_obs
        self.discount[i, 0] = discount
        self.index = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng: np.random.Generator, batch_size: int) -> list[torch.Tensor]:
        """A uniform minibatch (with replacement): tensors (N, k), (N, 1), (N, 1), (N, k), (N, 1).

        They are buffers this memory reuses, overwritten by the next `sample` (an update per env step
        allocates nothing for its minibatch)."""
        index = rng.integers(0, self.size, batch_size)
        if self._batch is None or len(self._batch[0][0]) != batch_size:
            arrays = [
                np.empty((batch_size, getattr(self, n).shape[1]), np.float32) for n in self.COLUMNS
            ]
            self._batch = [(array, torch.from_numpy(array)) for array in arrays]
        for name, (array, _) in zip(self.COLUMNS, self._batch, strict=True):
            np.take(getattr(self, name), index, axis=0, out=array)
        return [tensor for _, tensor in self._batch]

    def state_dict(self) -> dict[str, Any]:
        state: dict[str, Any] = {
            n: torch.from_numpy(getattr(self, n)[: self.size].copy()) for n in self.COLUMNS
        }
        return {**state, "size": self.size, "index": self.index}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.size, self.index = int(state["size"]), int(state["index"])
        for name in self.COLUMNS:
            getattr(self, name)[: self.size] = state[name].numpy()


class NStepWriter:
    """Turns an episode's steps into n-step transitions of the memory (eq. 7's target with n steps).

    Step k's transition holds R = Σ_{j<m} γ^j r_{k+j} over the next m = n steps (fewer at the episode's
    end), s′ = s_{k+m} and the discount on Q′(s′, μ′(s′)): γ^m, or 0 when the episode terminated within
    them (the absorbing tail is already in the last reward); a truncated episode keeps γ^m (bootstrap).
    """

    def __init__(self, memory: ReplayMemory, n_step: int, gamma: float) -> None:
        self.memory, self.n_step, self.gamma = memory, n_step, gamma
        self._pending: list[tuple[list[float], float, float]] = []

    def add(
        self,
        obs: list[float],
        action: float,
        reward: float,
        next_obs: list[float],
        terminated: bool,
        truncated: bool,
    ) -> None:
        """One step (φ(s_k), a_k, r_k, φ(s_{k+1})); at the episode's end the rest is written out too."""
        pending = self._pending
        pending.append((obs, action, reward))
        if terminated or truncated:
            while pending:
                self._write(next_obs, terminated)
        elif len(pending) == self.n_step:
            self._write(next_obs, False)

    def _write(self, next_obs: list[float], terminated: bool) -> None:
        pending = self._pending
        ret = 0.0
        for _, _, r in reversed(pending):
            ret = r + self.gamma * ret
        discount = 0.0 if terminated else self.gamma ** len(pending)
        obs, action, _ = pending.pop(0)
        self.memory.add(obs, action, ret, next_obs, discount)


@dataclass
class DDPGResult:
    """What `train_ddpg` returns."""

    log: pd.DataFrame
    """One row per round of training episodes and its greedy check, `LOG_COLUMNS` (`ddpg_log.csv`)."""
    policy: DDPGPolicy
    """The actor of the best greedy success (`DDPGConfig.patience`), or after the last round if none
    succeeded; with `keep = "validation"` the validation's best (`agent.ddpg_keep`); also
    `ddpg_policy.pt`."""
    solved_episode: int | None
    """The check (row) that starts the streak completing the stop rule (`agent.ddpg_stop.solved`), or
    None."""
    stop_reason: str
    """What ended the run and which actor it keeps, in words (`agent.ddpg_stop.stop_reason`)."""


LOG_COLUMNS = (
    "episode", "episodes", "start_d_stop", "start_speed", "steps", "env_steps", "return",
    "critic_loss", "noise", "outcome", "stop_distance", "greedy_steps", "greedy_return",
    "greedy_outcome", "greedy_stop_distance", "greedy_success", "greedy_successes",
    "greedy_start_success", "greedy_peak_acceleration", "greedy_overspeed", "road", "greedy_road",
    "seconds",
)  # fmt: skip
"""`ddpg_log.csv`, per round (1-based `episode`: the round, i.e. the greedy check after it; with
`n_envs = 1` one training episode): the training episodes so far; the round's first training episode's
start (d_stop m, speed m/s); the round's training steps over all egos and the total so far; the mean
return Σγ^k r_k (tail included) of its episodes, the mean critic loss over its updates (NaN before
learning starts), the noise scale at its end, the first episode's outcome and final d_stop (m); then
the greedy check from every `greedy_speeds` start (`agent.greedy.greedy_batch`): its steps summed over
the starts, their mean return, `sumo_net.success`'s verdict (all starts), how many succeeded and each
start's "S"/"F", the worst start's outcome, d_stop, peak |a| (m/s²) and overspeed share; the roads
(indices into the config's roads, 0 for one road) of the first training episode and of the greedy
check; and the wall time (s) since the previous row (their sum is the run's)."""

WALL_TIME_COLUMNS = ("seconds",)
"""Log columns that differ between identical runs."""

RESUMABLE_CHANGES = ("max_episodes", "checkpoint_every", "update")
"""Config fields a resumed run may change (none alters the rounds run so far; both updates give the
same numbers)."""


class TrainingState:
    """What a checkpoint holds: networks and optimisers, memory, noise, the generators, the log.

    The generators are spawned from the config's seed: `noise_rngs[i]` for ego i's pedal noise,
    `batch_rng` for minibatches, `start_rng` for random starts; each stream is used for nothing else.
    Ego 0's noise, the minibatches and the starts are the first three children of the seed, as before
    there were several egos; ego i > 0's noise is child i + 2.
    """

    def __init__(self, config: DDPGConfig) -> None:
        self.learner = Learner(config)
        self.memory = ReplayMemory(config.memory_size, config.input_map.width)
        children = np.random.SeedSequence(config.seed).spawn(2 + config.n_envs)
        self.rngs = [np.random.default_rng(child) for child in children]
        self.batch_rng, self.start_rng = self.rngs[1:3]
        self.noise_rngs = [self.rngs[0], *self.rngs[3:]]
        self.noise = GaussianPedalNoise(
            config.noise_std, config.noise_decay, config.noise_side, config.noise_floor
        )
        self.log: list[dict[str, Any]] = []  # a row per episode run, `LOG_COLUMNS`
        self.best_actor: dict[str, torch.Tensor] | None = None
        """The actor's weights after the check `best_episode` picks so far."""
        self.partial = config.every_road
        """Whether checks short of a success everywhere may be kept (`best_episode`)."""
        self.candidates = Candidates(config.keep_per_road) if config.keep == "validation" else None
        """With `keep = "validation"`: each road's best checks' actors (`agent.ddpg_keep`)."""
        self.averages = tuple(ActorAverage(b, self.learner.actor) for b in config.actor_averages)
        """The averages of the actor's weights (`DDPGConfig.actor_averages`), stepped after each
        update (`agent.ddpg_vector.training_round`)."""

    def keep_if_best(self, row: dict[str, Any]) -> None:
        """Keep the actor's weights (those the greedy run of `row`, the last logged, used) if it
        succeeded with the best return yet, and offer them to the validation's candidates."""
        if row["episode"] == best_episode(self.log, self.partial):
            self.best_actor = copy.deepcopy(self.learner.actor.state_dict())
        if self.candidates is not None:
            self.candidates.offer(row, self.learner.actor, self.averages)

    def state_dict(self) -> dict[str, Any]:
        return {
            "networks": self.learner.state_dict(),
            "memory": self.memory.state_dict(),
            "rngs": [rng.bit_generator.state for rng in self.rngs],
            "noise": self.noise.state_dict(),
            "log": self.log,
            "best_actor": self.best_actor,
            "candidates": None if self.candidates is None else self.candidates.state_dict(),
            "averages": [a.state_dict() for a in self.averages],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.learner.load_state_dict(state["networks"])
        self.memory.load_state_dict(state["memory"])
        for rng, rng_state in zip(self.rngs, state["rngs"], strict=True):
            rng.bit_generator.state = rng_state
        self.noise.load_state_dict(state["noise"])
        self.log = list(state["log"])
        self.best_actor = state["best_actor"]
        if self.candidates is not None:
            self.candidates.load_state_dict(state["candidates"])
        for average, saved in zip(self.averages, state.get("averages", []), strict=True):
            average.load_state_dict(saved)


def train_ddpg(
    config: DDPGConfig,
    reward: Reward,
    out_dir: str | Path,
    resume: bool = False,
    progress: bool = True,
) -> DDPGResult:
    """Train DDPG on `reward` on one vector env of this process; write config, log, checkpoints and the
    policy.

    Files in `out_dir`: `config.json` (the config and the reward), `ddpg_log.csv` (a row per round of
    training episodes and its greedy check, as it goes), `ddpg.pt` (checkpoint every
    `checkpoint_every` rows and at the end), `ddpg_policy.pt`. `resume`: continue from `ddpg.pt` if it
    exists (log rows after it are dropped and rerun); the run reaches the same result as one never
    interrupted.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = TrainingState(config)
    if resume and (out / "ddpg.pt").exists():
        run.load_state_dict(_load_checkpoint(out / "ddpg.pt", config, reward))
    record = {"ddpg": config.as_dict(), "reward": reward.as_dict()}
    write_json(out / "config.json", record)
    _write_log(out / "ddpg_log.csv", run.log)
    threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    settings = config.greedy_settings()
    egos = rewarded_egos(settings, reward, config.n_envs + settings.cases())
    try:
        _run_rounds(run, egos, config, out, record, progress)
    finally:
        egos.env.close()
        torch.set_num_threads(threads)
    return _result(run, config, reward, out, record)


def _result(
    run: TrainingState, config: DDPGConfig, reward: Reward, out: Path, record: dict[str, Any]
) -> DDPGResult:
    """The trained run's result: the kept actor (the greedy rule's, or the validation's with
    `keep = "validation"`) saved as `ddpg_policy.pt` with what the run did."""
    settings = config.greedy_settings()
    table = pd.DataFrame(run.log, columns=list(LOG_COLUMNS))
    first, best = solved_check(run.log, config), best_episode(run.log, config.every_road)
    reason = stop_reason(run.log, config, settings.speeds)
    episodes = run.log[-1]["episodes"] if run.log else 0
    kept = {"policy_episode": best}
    if run.candidates is not None:
        last = {"check": len(run.log), "actor": copy.deepcopy(run.learner.actor.state_dict()),
                "averages": [average.actor() for average in run.averages]}  # fmt: skip
        chosen = keep_by_validation(run.candidates, last, config, reward, out)
        run.best_actor, kept["policy_episode"] = chosen["actor"], chosen["check"]
        kept["validation_seconds"] = chosen["seconds"]
        reason += (f"; kept by validation: the actor of check {chosen['check']} "
                   f"({chosen['source']}), {chosen['validation_successes']} of "
                   f"{chosen['validation_cases']} validation cases (validation.csv)")  # fmt: skip
    about = {**record, "episodes": episodes, "solved_episode": first, **kept, "stop_reason": reason}
    if run.best_actor is not None:
        run.learner.actor.load_state_dict(run.best_actor)
    policy = DDPGPolicy.from_layers(linear_layers(run.learner.actor), about, config.inputs)
    policy.save(out / "ddpg_policy.pt")
    return DDPGResult(table, policy, first, reason)


def _run_rounds(
    run: TrainingState,
    egos: RewardedEgos,
    config: DDPGConfig,
    out: Path,
    record: dict[str, Any],
    progress: bool,
) -> None:
    """Rounds of `n_envs` training episodes (fewer in the last, to end at `max_episodes`), each
    followed by the greedy batch, until `finished`; a log row per round."""
    layers = linear_layers(run.learner.actor)
    settings = config.greedy_settings()
    done = run.log[-1]["episodes"] if run.log else 0
    bar = progress_bar(config.max_episodes, "DDPG", "ep", disable=not progress, initial=done)
    clock = time.perf_counter()
    try:
        while not finished(run.log, config):
            check, done = len(run.log) + 1, run.log[-1]["episodes"] if run.log else 0
            episodes = list(range(done + 1, min(done + config.n_envs, config.max_episodes) + 1))
            if config.lr_decay_from < 1.0:
                run.learner.set_lr_scale(lr_scale(config, done))
            row = {"episode": check} | training_round(run, egos, layers, config, episodes)
            row |= greedy_batch(egos, float64_layers(layers), settings, check, config.n_envs)
            row["seconds"], clock = time.perf_counter() - clock, time.perf_counter()
            _log_row(run, row, out, record, config)
            bar.update(len(episodes))
            bar.set_postfix(greedy=row["greedy_start_success"], noise=f"{run.noise.std:.2g}")
        _save_checkpoint(out / "ddpg.pt", record, run.state_dict())
    finally:
        bar.close()


def lr_scale(config: DDPGConfig, done: int) -> float:
    """The learning rates' factor for a round after `done` training episodes: 1 until
    f·E (f = `lr_decay_from`, E = `max_episodes`), then (E − done) / ((1 − f) E), falling linearly to 0
    at E; a function of `done` alone, so a resumed run takes the same rates."""
    last = config.max_episodes * (1.0 - config.lr_decay_from)
    return 1.0 if last == 0.0 else min(1.0, (config.max_episodes - done) / last)


def _log_row(
    run: TrainingState, row: dict[str, Any], out: Path, record: dict[str, Any], config: DDPGConfig
) -> None:
    """Append a finished row (with the training episodes and steps so far) to the log and
    `ddpg_log.csv`, keep the actor if its greedy run is the best, and checkpoint every
    `checkpoint_every` rows."""
    last = run.log[-1] if run.log else {"env_steps": 0, "episodes": 0}
    row["env_steps"] = last["env_steps"] + row["steps"]
    row["episodes"] = last["episodes"] + row["episodes"]
    run.log.append(row)
    run.keep_if_best(row)
    _append_log(out / "ddpg_log.csv", row)
    if row["episode"] % config.checkpoint_every == 0:
        _save_checkpoint(out / "ddpg.pt", record, run.state_dict())


def _save_checkpoint(path: Path, record: dict[str, Any], state: dict[str, Any]) -> None:
    """`ddpg.pt`: the config and reward (`record`) and a `TrainingState.state_dict()`."""
    state = {**record, **state}
    atomic_write(path, lambda f: torch.save(state, f), binary=True)


def training_start(config: DDPGConfig, scenario: Scenario, rng: np.random.Generator) -> dict[str, Any]:
    """Reset options of a training episode: the departure at `initial_speed`, or a random start.

    With probability `random_starts`, the start lies uniformly on the route's lanes (never in a
    junction) up to `start_margin` m before the line, at a speed uniform in `start_speeds` capped to
    √(2 b (d_stop − 2 m)), b = `start_deceleration`: a car that can still stop comfortably; with
    `start_cap = "fair"` also to `fair_start` on the limits from the start on (`limits_ahead`).
    """
    if config.random_starts == 0.0 or rng.random() >= config.random_starts:
        return {"initial_speed": config.initial_speed, "start_position": None}
    stop = scenario.stop.position
    end = stop - config.start_margin
    pieces = [(a, min(a + length, end)) for _, a, length in scenario.route_lanes if a < end]
    u = float(rng.uniform(0.0, sum(b - a for a, b in pieces)))  # a distance along the pieces
    for a, b in pieces:
        if u < b - a:
            break
        u -= b - a
    position = a + min(u, b - a - 1e-6)
    cap = math.sqrt(2.0 * config.start_deceleration * (stop - position - 2.0))
    if config.start_cap == "fair":
        cap = fair_start(cap, limits_ahead(scenario, position))
    low, high = (min(v, cap) for v in config.start_speeds)
    return {"initial_speed": float(rng.uniform(low, high)), "start_position": position}


def limits_ahead(scenario: Scenario, position: float) -> list[tuple[float, float]]:
    """(distance m from `position`, limit m/s) of the stretch at `position` (at 0) and of each change
    of limit after it: `fair_start`'s `limits` for a start at `position` (m along the route)."""
    changes = [(at - position, limit) for at, limit in scenario.limit_changes if at > position]
    return [(0.0, scenario.limit_at(position)), *changes]


def _load_checkpoint(path: Path, config: DDPGConfig, reward: Reward) -> dict[str, Any]:
    """The checkpoint's contents, after checking it belongs to this config and reward."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # a truncated or foreign file
        raise InputError(f"{path}: not a DDPG checkpoint ({type(error).__name__})") from None
    saved = {k: v for k, v in state["ddpg"].items() if k not in RESUMABLE_CHANGES}
    wanted = {k: v for k, v in config.as_dict().items() if k not in RESUMABLE_CHANGES}
    if saved != wanted or state["reward"] != reward.as_dict():
        changed = sorted(k for k in wanted if saved.get(k) != wanted[k]) or ["reward"]
        raise InputError(f"{path}: cannot resume, the config differs in {', '.join(changed)}")
    return state


def _write_log(path: Path, log: list[dict[str, Any]]) -> None:
    def write(handle: IO[str]) -> None:
        writer = csv.DictWriter(handle, fieldnames=LOG_COLUMNS)
        writer.writeheader()
        writer.writerows(log)

    atomic_write(path, write)


def _append_log(path: Path, row: dict[str, Any]) -> None:
    with path.open("a", newline="") as handle:
        csv.DictWriter(handle, fieldnames=LOG_COLUMNS).writerow(row)
