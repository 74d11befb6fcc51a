"""The registered env's entry points: `sumo_net/StopSign-v0` with a learner's reward and observation.

    gym.make("sumo_net/StopSign-v0", reward="runs/shipped/girl.json", observation="features")
    gym.make_vec("sumo_net/StopSign-v0", num_envs=16, reward="paper", observation="features")

Options (both also for `gym.make_vec`'s native vector env; every other keyword goes to the env):

- `reward`: None (the env's own 0: rewards are the task's), a `girl.json` of `apprentice irl fit`
  (its weights, feature set and constants: `irl.reward.Reward.from_girl`), "paper" (the paper's fixed
  ω on its eq. 10-12 features) or a `Reward`. The env then returns r = ωᵀϕ(s_k) with the absorbing
  tail in the terminal reward (`irl.reward.WeightedReward`, `irl.vector_reward.VectorWeightedReward`).
- `gamma`: the tail's discount; default the girl.json's γ (GIRL's 0.995 otherwise). Use the learner's.
- `observation`: "state" (default: the env's raw `OBS_FIELDS`), "scaled" (each field over its bound,
  in [-1, 1]) or "features" (the 9 policy features φ(s)): `irl.observations`.

A missing or broken girl.json, an unknown name or a γ outside (0, 1) is one `InputError` naming it.
`sumo_net` registers these entry points by name (a string), so it never imports this module: the
import arrows stay sumo_net → irl. With no option given the env is `StopSignEnv` itself, unwrapped.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from irl.girl_inputs import GIRL_GAMMA
from irl.observations import LearnerObservation, VectorLearnerObservation, check_observation
from irl.reward import Reward, WeightedReward
from irl.reward_features import PAPER_WEIGHTS
from irl.vector_reward import VectorWeightedReward
from sumo_net.env import RENDER_MODES, StopSignEnv
from sumo_net.errors import InputError
from sumo_net.vector_env import StopSignVectorEnv

PAPER_REWARD = "paper"
"""The `reward` value of the paper's fixed ω (`irl.reward_features.PAPER_WEIGHTS`, `paper` terms)."""


def check_reward(reward: object, gamma: object) -> tuple[Reward | None, float]:
    """The `Reward` and the tail's γ of the `reward` and `gamma` options (module docstring)."""
    if gamma is not None and (
        isinstance(gamma, bool) or not isinstance(gamma, int | float) or not 0.0 < gamma < 1.0
    ):
        raise InputError(f"gamma must be a number in (0, 1), got {gamma!r}")
    if reward is None or isinstance(reward, Reward):
        return reward, GIRL_GAMMA if gamma is None else float(gamma)
    if reward == PAPER_REWARD:
        return Reward(np.array(PAPER_WEIGHTS), "paper"), GIRL_GAMMA if gamma is None else float(gamma)
    if not isinstance(reward, str | Path):
        raise InputError(
            f"reward must be a girl.json path, {PAPER_REWARD!r} or a Reward, got {reward!r}"
        )
    recovered = Reward.from_girl(reward)
    if gamma is None:
        gamma = json.loads(Path(reward).read_text()).get("gamma", GIRL_GAMMA)
    return recovered, float(gamma)


def make_env(
    reward: Reward | str | Path | None = None,
    observation: str = "state",
    gamma: float | None = None,
    **kwargs: Any,
) -> gym.Env:
    """A `StopSignEnv(**kwargs)` with the learner's reward and observation (module docstring)."""
    recovered, gamma = check_reward(reward, gamma)
    observation = check_observation(observation)
    env: gym.Env = StopSignEnv(**kwargs)
    if recovered is not None:
        env = WeightedReward(env, recovered, gamma)
    if observation != "state":
        env = LearnerObservation(env, observation)
    return env


make_env.metadata = {"render_modes": list(RENDER_MODES)}  # type: ignore[attr-defined]
"""Every mode, "human" included, so that `gym.make(render_mode="human")` reaches the env, whose error
says what is missing, rather than gymnasium's HumanRendering, which asks for pygame."""


def make_vector_env(
    num_envs: int = 1,
    reward: Reward | str | Path | None = None,
    observation: str = "state",
    gamma: float | None = None,
    **kwargs: Any,
) -> gym.vector.VectorEnv:
    """A `StopSignVectorEnv(num_envs, **kwargs)` with the learner's reward and observation."""
    recovered, gamma = check_reward(reward, gamma)
    observation = check_observation(observation)
    env: gym.vector.VectorEnv = StopSignVectorEnv(num_envs, **kwargs)
    if recovered is not None:
        env = VectorWeightedReward(env, recovered, gamma)
    if observation != "state":
        env = VectorLearnerObservation(env, observation)
    return env
