"""Stable-Baselines3's DDPG on the stop-sign env, as any gymnasium env: 4 envs in a DummyVecEnv and an
EvalCallback with an env of its own, all in this one process (the first env runs libsumo, the others
their own sumo over TraCI: `sumo_net.backend`).

The env's own reward is 0 (rewards are the task's), so the learner is given one through
`irl.reward.WeightedReward`: r(s) = ωᵀϕ(s), with the absorbing tail γ/(1 − γ) ωᵀϕ_abs in the terminal
reward, at the learner's γ. By default ω is the paper's fixed one (`paper` features); `--girl` takes the
reward GIRL recovered in a run instead. Needs the `sb3` extra: pip install -e '.[sb3]'.

    python examples/sb3_ddpg.py [--girl runs/default/girl.json] [--steps 20000] [--out runs/sb3_ddpg]
"""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DDPG
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.noise import NormalActionNoise

from irl.girl_inputs import GIRL_GAMMA
from irl.reward import Reward, WeightedReward
from irl.reward_features import PAPER_WEIGHTS
from sumo_net import ENV_ID


def rewarded_env(reward: Reward, gamma: float, **kwargs) -> gym.Env:
    """The registered env with reward r(s) = ωᵀϕ(s). Handed to make_vec_env as a callable rather than
    as its `wrapper_class`, which goes inside the Monitor: EvalCallback would then see the env's 0."""
    return WeightedReward(gym.make(ENV_ID, **kwargs), reward, gamma)


def train(reward: Reward, steps: int, out: Path, n_envs: int = 4, seed: int = 0) -> DDPG:
    """DDPG for `steps` env steps (all envs together) on `reward`; the best greedy model (EvalCallback:
    5 episodes every 2,000 steps, or halfway through a shorter run) and `evaluations.npz` go to `out`,
    the last model to out/last.zip."""
    make = partial(rewarded_env, reward, GIRL_GAMMA)
    envs = make_vec_env(make, n_envs=n_envs, seed=seed)
    eval_env = make_vec_env(make, n_envs=1, seed=seed + 1000)
    callback = EvalCallback(
        eval_env,
        n_eval_episodes=5,
        eval_freq=max(min(2_000, steps // 2) // n_envs, 1),
        best_model_save_path=str(out),
        log_path=str(out),
        verbose=0,
    )
    noise = NormalActionNoise(np.zeros(1), np.full(1, 0.1))
    model = DDPG(
        "MlpPolicy", envs, gamma=GIRL_GAMMA, action_noise=noise, learning_starts=min(1_000, steps // 2),
        seed=seed, verbose=0,
    )  # fmt: skip
    try:
        model.learn(total_timesteps=steps, callback=callback, progress_bar=False)
        model.save(out / "last.zip")
    finally:
        envs.close()
        eval_env.close()
    return model


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--girl", type=Path, help="girl.json of a run (default: the paper's fixed ω)")
    parser.add_argument("--steps", type=int, default=20_000, help="env steps, all envs together")
    parser.add_argument("--out", type=Path, default=Path("runs/sb3_ddpg"), help="output folder")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)  # 64-unit networks: more threads only contend (bench/sb3_compare.py)
    reward = Reward.from_girl(args.girl) if args.girl else Reward(np.array(PAPER_WEIGHTS), "paper")
    args.out.mkdir(parents=True, exist_ok=True)
    train(reward, args.steps, args.out)
    print(
        f"wrote {args.out / 'last.zip'}, {args.out / 'best_model.zip'}, {args.out / 'evaluations.npz'}"
    )


if __name__ == "__main__":
    main()
