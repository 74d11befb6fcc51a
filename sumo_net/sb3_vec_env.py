"""Stable-Baselines3's `VecEnv` on the native vector env: N egos in one SUMO for SB3's learners.

    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import VecMonitor
    vector = gym.make_vec(ENV_ID, num_envs=16, reward="runs/shipped/girl.json",
                          observation="features", autoreset_mode="Disabled")
    model = SAC("MlpPolicy", VecMonitor(SB3VecEnv(vector)))

SB3 resets an ended env inside `step_wait` and hands its last observation over in
`info["terminal_observation"]`, with `info["TimeLimit.truncated"]` on a time-out (so that the value is
bootstrapped there and zeroed at `terminated`). The vector env must therefore run with gymnasium's
DISABLED autoreset: after a step, the adapter resets the egos that ended with `reset_mask`, which
leaves the others driving. SB3's `seed(s)` seeds the next reset, ego i with s + i, as SB3's own
`DummyVecEnv` does; a restart within training draws from the ego's generator (reproducible).
`reset_options(rng, mask)` (optional) gives the options of every reset the adapter makes, e.g. a start
speed and road per ego drawn from `rng`, a generator seeded by `seed()` (else the env's own defaults).
Needs the `sb3` extra. gymnasium's info (a dict of (N,) arrays with `_key` masks) becomes SB3's list
of N dicts, each with the keys its ego has.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from sumo_net.errors import InputError

ResetOptions = Callable[[np.random.Generator, np.ndarray], dict[str, Any]]
"""(generator, (N,) bool mask of the egos being reset) → the vector env's reset options."""


def per_env_infos(info: dict[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """gymnasium's vector info (values (N, ...), masks `_key` (N,) bool) as N dicts, one per env."""
    infos: list[dict[str, Any]] = [{} for _ in range(num_envs)]
    for key, values in info.items():
        if key.startswith("_"):
            continue
        mask = info.get(f"_{key}")
        for i in range(num_envs) if mask is None else np.flatnonzero(mask):
            infos[i][key] = values[i]
    return infos


class SB3VecEnv(VecEnv):
    """A gymnasium vector env with DISABLED autoreset and `reset_mask` (`StopSignVectorEnv`, possibly
    wrapped by `irl.learner_env`'s options) as an SB3 `VecEnv`; see the module docstring."""

    def __init__(self, env: gym.vector.VectorEnv, reset_options: ResetOptions | None = None) -> None:
        mode = env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.DISABLED:
            raise InputError(
                f"SB3VecEnv needs a vector env with autoreset_mode='Disabled', got {mode!r}"
            )
        self.env = env  # before VecEnv's own set-up, which reads `render_mode` through `get_attr`
        self.reset_options = reset_options
        self._rng = np.random.default_rng()
        self._actions: np.ndarray | None = None
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """SB3's seeding of the next reset (ego i gets seed + i), and of `reset_options`' generator."""
        self._rng = np.random.default_rng(seed)
        return super().seed(seed)

    def _options_for(self, mask: np.ndarray, given: dict[str, Any]) -> dict[str, Any] | None:
        """A reset's options: `reset_options`' draw for the egos of `mask`, then `given` over it."""
        drawn = {} if self.reset_options is None else self.reset_options(self._rng, mask)
        options = {**drawn, **given}
        return options or None

    def reset(self) -> np.ndarray:
        """(N, k) first observations; seeds from `seed()` and options from `set_options()` (one dict
        for all egos: the vector env takes an option once or as one value per ego)."""
        seeds = None if all(seed is None for seed in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options else {}
        if any(other != options for other in self._options):
            raise InputError("SB3VecEnv: set_options must give every env the same options")
        everyone = np.ones(self.num_envs, dtype=bool)
        obs, info = self.env.reset(seed=seeds, options=self._options_for(everyone, options))
        self.reset_infos = per_env_infos(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32).reshape(self.num_envs, -1)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """SB3's step: (N, k) observations (a new episode's first where one ended), (N,) float32
        rewards, (N,) dones, N infos (`terminal_observation`, `TimeLimit.truncated` where it ended)."""
        obs, rewards, terminated, truncated, info = self.env.step(self._actions)
        dones = np.logical_or(terminated, truncated)
        infos = per_env_infos(info, self.num_envs)
        if dones.any():
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            options = self._options_for(dones, {"reset_mask": dones})
            fresh, reset_info = self.env.reset(options=options)
            obs = np.where(dones[:, None], fresh, obs)
            for i, extra in enumerate(per_env_infos(reset_info, self.num_envs)):
                if dones[i]:
                    self.reset_infos[i] = extra
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        """The vector env's attribute, once per env asked for (all egos share one env)."""
        return [getattr(self.env, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
    ) -> list[Any]:
        """The vector env's method, called once; its result given for each env asked for."""
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> Sequence[bool]:
        """Whether a gymnasium wrapper of this class wraps the egos: never (they share a vector env)."""
        return [False] * len(self._get_indices(indices))
