"""DDPG on the vector env against one ego: the shipped road's DDPG stage at several `n_envs` and updates.

Each run is configs/shipped.toml's DDPG stage (its `[ddpg]` settings, GIRL's reward and γ from a trained
run's `girl.json`) with the egos and updates given, then its policy from 30, 50, 60 and 70 km/h on the
default road (`sumo_net.success`). Per run: training episodes and greedy checks, env steps (training over
all egos, greedy over all starts), the first and tenth greedy success from every start (episodes and env
steps), whether and where the stop rule fired, wall and CPU seconds. `n_envs = 1`, `gradient_steps = 1`
is the single-env DDPG before the vector env, number for number.

    python bench/ddpg_vector.py RUN_FOLDER OUT.jsonl '{"n_envs": 4, "gradient_steps": 4}' ...
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.actor import DDPGPolicy
from agent.ddpg import DDPGConfig, train_ddpg
from apprentice.config import load_config
from apprentice.pipeline import SHIPPED_CONFIG
from irl.reward import Reward
from irl.reward_fit import girl_gamma
from sumo_net.env import StopSignEnv
from sumo_net.ranges import KMH
from sumo_net.trajectory import Trajectory, success

SPEEDS_KMH = (30.0, 50.0, 60.0, 70.0)


def drives(policy: DDPGPolicy) -> list[tuple[float, str, float, bool]]:
    """(km/h, outcome, final d_stop m, success) of the policy's drive from each of `SPEEDS_KMH`."""
    env, rows = StopSignEnv(), []
    try:
        for kmh in SPEEDS_KMH:
            obs, _ = env.reset(seed=0, options={"initial_speed": kmh * KMH})
            states, pedals = [env.state_values], []
            while True:
                pedals.append(policy(obs))
                obs, _, terminated, truncated, info = env.step(np.array(pedals[-1:], np.float32))
                states.append(env.state_values)
                if terminated or truncated:
                    break
            trajectory = Trajectory(np.array(states), np.array(pedals), info["outcome"], info["d_final"])
            rows.append((kmh, info["outcome"], float(info["d_final"]), success(trajectory).success))
    finally:
        env.close()
    return rows


def one_run(trained: Path, settings: dict[str, Any]) -> dict[str, Any]:
    """`make train`'s DDPG stage with `settings` over its `[ddpg]`; what the module docstring lists."""
    section = load_config(SHIPPED_CONFIG)["ddpg"]
    gamma = girl_gamma(trained / "girl.json")
    config = DDPGConfig(**{"gamma": gamma, **section, **settings})
    with tempfile.TemporaryDirectory() as out:
        wall, cpu = time.perf_counter(), time.process_time()
        result = train_ddpg(config, Reward.from_girl(trained / "girl.json"), out, progress=False)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    log = result.log
    ok = log[log["greedy_success"]]
    nth = {k: (int(ok["episodes"].iloc[k - 1]), int(ok["env_steps"].iloc[k - 1])) if len(ok) >= k
           else None for k in (1, 10)}  # fmt: skip
    return {
        "settings": settings, "episodes": int(log["episodes"].iloc[-1]), "checks": len(log),
        "training_steps": int(log["steps"].sum()), "greedy_steps": int(log["greedy_steps"].sum()),
        "all_start_successes": len(ok), "first_success": nth[1], "tenth_success": nth[10],
        "solved_check": result.solved_episode, "policy_check": result.policy.info["policy_episode"],
        "wall_s": wall, "cpu_s": cpu, "drives": drives(result.policy), "stop_reason": result.stop_reason,
    }  # fmt: skip


def main() -> None:
    trained, out = Path(sys.argv[1]), Path(sys.argv[2])
    for given in sys.argv[3:]:
        row = one_run(trained, json.loads(given))
        with out.open("a") as handle:
            handle.write(json.dumps(row) + "\n")
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
