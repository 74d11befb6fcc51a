"""Our DDPG against Stable-Baselines3's on the same env, reward, networks and hyperparameters.

Both learn on `WeightedReward(StopSignEnv())` with the paper's ω and features (the absorbing tail inside
the terminal reward, since SB3 zeroes the value at `terminated`), observations φ(s), 64-64 networks, the
same memory, learning start, batch, τ, γ and exploration (SB3's noise classes cannot decay per step, so
`DecayingNoise` below does). SB3 has one learning rate for actor and critic: it gets the actor's. After
every episode each greedy policy is evaluated from 60 km/h in a rollout worker (its own SUMO).
Per run: wall time, env steps per second, and the first episode from which the greedy policy succeeds
20 evaluations in a row. Needs the `bench` extra: `pip install -e '.[bench]'`.

Run: `.venv/bin/python bench/sb3_compare.py [--seeds 3] [--episodes N]`; writes bench/sb3_compare.md.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.actor import DDPGPolicy
from agent.ddpg import DDPGConfig, linear_layers, solved_episode, train_ddpg
from agent.reward import Reward, WeightedReward
from irl.policy_features import single_state_features
from irl.reward_features import PAPER_WEIGHTS
from sumo_net import Case, RolloutPool, StopSignEnv, success

HERE = Path(__file__).resolve().parent
REWARD = Reward(np.array(PAPER_WEIGHTS), "paper")


class PolicyFeatures(gym.ObservationWrapper):
    """Observations as the 9 policy features φ(s), the input of both DDPGs."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(9,), dtype=np.float32)

    def observation(self, observation):
        return np.array(single_state_features(observation), dtype=np.float32)


def run_sb3(config: DDPGConfig, pool: RolloutPool) -> dict:
    from stable_baselines3 import DDPG
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import ActionNoise

    class DecayingNoise(ActionNoise):
        """Gaussian noise of std σ, ×decay per step once learning has started (the paper's Alg. 1)."""

        def __init__(self) -> None:
            super().__init__()
            self.rng = np.random.default_rng(config.seed)
            self.std, self.calls = config.noise_std, 0

        def __call__(self) -> np.ndarray:
            self.calls += 1
            if self.calls > config.learning_starts:
                self.std = max(self.std * config.noise_decay, config.noise_floor)
            return self.rng.normal(0.0, self.std, size=1)

    class GreedyEvaluation(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.successes: list[bool] = []

        def _on_step(self) -> bool:
            if self.locals["dones"][0]:
                policy = DDPGPolicy.from_layers(linear_layers(self.model.actor.mu))
                (trajectory,) = pool.run(policy, [Case(60 / 3.6, seed=len(self.successes))])
                self.successes.append(success(trajectory).success)
            return len(self.successes) < config.max_episodes

    env = PolicyFeatures(WeightedReward(StopSignEnv(), REWARD, config.gamma))
    model = DDPG(
        "MlpPolicy",
        env,
        learning_rate=config.actor_lr,
        buffer_size=config.memory_size,
        learning_starts=config.learning_starts,
        batch_size=config.batch_size,
        tau=config.tau,
        gamma=config.gamma,
        train_freq=1,
        gradient_steps=1,
        action_noise=DecayingNoise(),
        policy_kwargs={"net_arch": list(config.hidden)},
        seed=config.seed,
        device="cpu",
    )
    callback = GreedyEvaluation()
    start = time.perf_counter()
    model.learn(total_timesteps=10_000_000, callback=callback)
    seconds = time.perf_counter() - start
    steps = model.num_timesteps
    env.close()
    solved = solved_episode(np.array(callback.successes), config.success_streak)
    return {
        "seconds": seconds,
        "env_steps": steps,
        "steps_per_s": steps / seconds,
        "solved_at": solved,
        "episodes": len(callback.successes),
    }


def run_ours(config: DDPGConfig) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        result = train_ddpg(config, REWARD, folder, progress=False)
        seconds = time.perf_counter() - start
    steps = int(result.log["steps"].sum())
    return {
        "seconds": seconds,
        "env_steps": steps,
        "steps_per_s": steps / seconds,
        "solved_at": result.solved_episode,
        "episodes": len(result.log),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=None, help="max episodes (default DDPGConfig's)")
    args = parser.parse_args()
    base = DDPGConfig(stop_at_streak=True)
    if args.episodes:
        base = replace(base, max_episodes=args.episodes)
    rows = []
    with RolloutPool(1) as pool:
        for seed in range(args.seeds):
            config = replace(base, seed=seed)
            rows.append({"implementation": "ours", "seed": seed, **run_ours(config)})
            rows.append({"implementation": "sb3", "seed": seed, **run_sb3(config, pool)})
            print(rows[-2], rows[-1], flush=True)
    lines = [
        "| implementation | seed | episodes | solved at | env steps | wall s | env steps/s |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['implementation']} | {r['seed']} | {r['episodes']} | {r['solved_at']} | "
            f"{r['env_steps']} | {r['seconds']:.0f} | {r['steps_per_s']:.0f} |"
        )
    for name in ("ours", "sb3"):
        mine = [r for r in rows if r["implementation"] == name]
        solved = [r["solved_at"] if r["solved_at"] is not None else np.inf for r in mine]
        lines.append(
            f"| **{name}, median** | | | {np.median(solved)} | | | "
            f"{np.median([r['steps_per_s'] for r in mine]):.0f} |"
        )
    (HERE / "sb3_compare.md").write_text("\n".join(lines) + "\n")
    (HERE / "sb3_compare.json").write_text(json.dumps(rows, indent=2, default=str) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
