"""DDPG's cost per env step: the update by autograd against `agent.mlp`'s by hand, and whole training
runs.

- Update: µs per update (minibatch drawn included) on a full replay memory of random transitions, the
  default 64-64 networks on one torch thread, best of 10 blocks; the two learners interleaved. The
  autograd learner is the reference the hand-written update equals bit for bit
  (tests/agent/test_mlp.py).
- Training: `train_ddpg` with the default `DDPGConfig` on the paper's fixed reward (as
  `bench/sb3_compare.py`'s "ours"), training env steps per wall second (greedy steps not counted, as
  in that comparison); every run's log must be the same.

    python bench/ddpg_speed.py [--episodes N] [--rounds 2]     # writes bench/ddpg_speed.{md,json}
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.ddpg import WALL_TIME_COLUMNS, DDPGConfig, Learner, ReplayMemory, train_ddpg
from irl.reward import Reward
from irl.reward_features import PAPER_WEIGHTS

HERE = Path(__file__).resolve().parent
REWARD = Reward(np.array(PAPER_WEIGHTS), "paper")


class AutogradLearner:
    """DDPG's update as autograd and `torch.optim.Adam(fused=True)` compute it, on copies of a
    `Learner`'s networks: eqs. 7–8 and the soft target update, as `agent.ddpg` ran it before
    `agent.mlp`."""

    def __init__(self, learner: Learner, config: DDPGConfig) -> None:
        self.actor, self.critic = copy.deepcopy(learner.actor), copy.deepcopy(learner.critic)
        self.actor_target = copy.deepcopy(learner.actor_target)
        self.critic_target = copy.deepcopy(learner.critic_target)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), config.actor_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), config.critic_lr, fused=True)
        self._online = [*self.actor.parameters(), *self.critic.parameters()]
        self._targets = [*self.actor_target.parameters(), *self.critic_target.parameters()]
        self.tau = config.tau

    def update(self, batch: list[torch.Tensor]) -> float:
        """One critic step (eq. 7), one actor step (eq. 8), a soft target update; returns the loss L."""
        obs, action, reward, next_obs, discount = batch
        with torch.no_grad():
            next_q = self.critic_target(torch.cat([next_obs, self.actor_target(next_obs)], dim=1))
            target = reward + discount * next_q
        critic_loss = nn.functional.mse_loss(self.critic(torch.cat([obs, action], dim=1)), target)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()
        actor_loss = -self.critic(torch.cat([obs, self.actor(obs)], dim=1)).mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()
        with torch.no_grad():
            torch._foreach_lerp_(self._targets, self._online, self.tau)
        return critic_loss.item()

    def state_dict(self) -> dict[str, Any]:
        """As `Learner.state_dict`."""
        return {name: getattr(self, name).state_dict() for name in Learner.NETWORKS}


def random_memory(size: int, seed: int) -> ReplayMemory:
    """A full replay memory of standard normal transitions."""
    memory = ReplayMemory(size)
    rng = np.random.default_rng(seed)
    for name in memory.COLUMNS:
        column = getattr(memory, name)
        column[:] = rng.standard_normal(column.shape).astype(np.float32)
    memory.size = size
    return memory


def update_microseconds(rounds: int = 3, updates: int = 2000) -> dict[str, float]:
    """µs per update of each learner (best of 10 blocks, interleaved `rounds` times; the best)."""
    config = DDPGConfig()
    threads = torch.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    ours = Learner(config)
    learners = {"autograd": AutogradLearner(ours, config), "by_hand": ours}
    memory, rng = random_memory(config.memory_size, seed=0), np.random.default_rng(1)
    best = dict.fromkeys(learners, float("inf"))
    for _ in range(rounds):
        for name, learner in learners.items():
            for _ in range(10):
                start = time.perf_counter()
                for _ in range(updates // 10):
                    learner.update(memory.sample(rng, config.batch_size))
                seconds = (time.perf_counter() - start) / (updates // 10)
                best[name] = min(best[name], seconds * 1e6)
    torch.set_num_threads(threads)
    return best


def training_run(episodes: int | None, folder: Path) -> dict[str, Any]:
    """One default training run: wall s, training env steps, their rate; its log is kept in `folder`."""
    config = DDPGConfig() if episodes is None else replace(DDPGConfig(), max_episodes=episodes)
    start = time.perf_counter()
    result = train_ddpg(config, REWARD, folder, progress=False)
    seconds = time.perf_counter() - start
    steps = int(result.log["steps"].sum())
    return {"seconds": seconds, "env_steps": steps, "steps_per_s": steps / seconds}


def training_speed(rounds: int, episodes: int | None) -> dict[str, Any]:
    """`rounds` training runs; the median rate, and whether every run's log is the same."""
    runs, logs = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(rounds):
            folder = Path(tmp) / str(k)
            runs.append(training_run(episodes, folder))
            logs.append(pd.read_csv(folder / "ddpg_log.csv").drop(columns=list(WALL_TIME_COLUMNS)))
            print(f"  run {k}: {runs[-1]}", flush=True)
    same = all(log.equals(logs[0]) for log in logs)
    return {"runs": runs, "steps_per_s": float(np.median([r["steps_per_s"] for r in runs])),
            "same_logs": same}  # fmt: skip


def measure(rounds: int = 2, episodes: int | None = None) -> dict[str, Any]:
    """Both measurements and the machine's load average (1 min) before them."""
    load = os.getloadavg()[0]
    return {
        "load_1min": load,
        "update_us": update_microseconds(),
        "training": training_speed(rounds, episodes),
    }


def rows(measured: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(measure, value, target) rows for the speed table."""
    update, training = measured["update_us"], measured["training"]["steps_per_s"]
    by_hand = f"{update['autograd']:.0f} → {update['by_hand']:.0f}"
    return [
        ("DDPG update (µs), autograd → by hand", by_hand, ""),
        ("DDPG env steps/s while training", f"{training:,.0f}", "≥ 2,500"),
        ("… every run's log the same", str(measured["training"]["same_logs"]), "True"),
    ]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=None, help="max episodes (default config's)")
    parser.add_argument("--rounds", type=int, default=2)
    args = parser.parse_args()
    measured = measure(args.rounds, args.episodes)
    lines = ["| measure | value | target |", "|---|---|---|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows(measured)]
    lines += [
        "",
        f"Load average (1 min) before: {measured['load_1min']:.2f}, on {os.cpu_count()} cores.",
    ]
    (HERE / "ddpg_speed.md").write_text("\n".join(lines) + "\n")
    (HERE / "ddpg_speed.json").write_text(json.dumps(measured, indent=2) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
