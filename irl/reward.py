"""The task's reward r = ωᵀϕ(s): GIRL's (or given) weights applied to the reward features, in one place.

`Reward` weights episodes as arrays (REINFORCE, evaluation); `WeightedReward` is the gymnasium wrapper
(DDPG, Stable-Baselines3): its reward of the last step includes the absorbing tail γ/(1 − γ) ωᵀϕ_abs
(DESIGN.md), so algorithms that zero the value at `terminated` still see it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from irl.reward_features import (
    DEFAULT_CONFIG,
    FEATURE_NAMES,
    RewardConfig,
    check_feature_set,
    episode_features,
)
from irl.reward_wrapper import RewardFeatures
from sumo_net.errors import InputError
from sumo_net.trajectory import Trajectory


@dataclass(frozen=True)
class Reward:
    """r(s) = ωᵀϕ(s) for a feature set and its constants."""

    weights: np.ndarray
    """(3,) ω, on the simplex for GIRL's results."""
    feature_set: str = "smooth"
    config: RewardConfig = field(default=DEFAULT_CONFIG)

    def __post_init__(self) -> None:
        weights = np.asarray(self.weights, dtype=np.float64).reshape(len(FEATURE_NAMES))
        if not np.all(np.isfinite(weights)):
            raise InputError(f"reward weights must be finite numbers, got {weights}")
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "feature_set", check_feature_set(self.feature_set))

    @staticmethod
    def from_girl(path: str | Path) -> Reward:
        """The reward GIRL recovered (`girl.json` of `apprentice irl fit`)."""
        path = Path(path)
        try:
            girl = json.loads(path.read_text())
            weights = [girl["weights"][name] for name in FEATURE_NAMES]
            config = RewardConfig.from_dict(girl.get("reward_config", {}))
            return Reward(np.array(weights), girl["feature_set"], config)
        except FileNotFoundError:
            raise InputError(f"{path}: no such GIRL result") from None
        except (json.JSONDecodeError, KeyError, TypeError) as error:
            raise InputError(f"{path}: not a GIRL result ({error!r})") from None

    def as_dict(self) -> dict[str, Any]:
        return {
            "weights": dict(zip(FEATURE_NAMES, self.weights.tolist(), strict=True)),
            "feature_set": self.feature_set,
            "reward_config": self.config.as_dict(),
        }

    def episode_features(self, trajectory: Trajectory, gamma: float) -> np.ndarray:
        """(T, 3) features of each action step, the tail in the last row."""
        return episode_features(self.feature_set, trajectory, None, None, gamma, self.config)

    def rewards(self, trajectory: Trajectory, gamma: float) -> np.ndarray:
        """(T,) r_k = ωᵀϕ(s_k), the last with the tail."""
        return self.episode_features(trajectory, gamma) @ self.weights

    def feature_returns(self, trajectory: Trajectory, gamma: float) -> np.ndarray:
        """(3,) Σ_k γ^k ϕ(s_k), tail included: each feature's discounted return."""
        features = self.episode_features(trajectory, gamma)
        return (gamma ** np.arange(len(features))) @ features

    def discounted_return(self, trajectory: Trajectory, gamma: float) -> float:
        """Σ_k γ^k r_k, tail included."""
        return float(self.feature_returns(trajectory, gamma) @ self.weights)


class WeightedReward(gym.Wrapper):
    """A stop-sign env whose reward is ωᵀϕ(s_k), with the absorbing tail inside the terminal reward."""

    def __init__(self, env: gym.Env, reward: Reward, gamma: float) -> None:
        super().__init__(RewardFeatures(env, reward.feature_set, reward.config, gamma))
        self._weights = reward.weights.tolist()

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        values = info["reward_features"].values()
        reward = sum(w * x for w, x in zip(self._weights, values, strict=True))
        return obs, reward, terminated, truncated, info
