"""Env overhead against a raw libsumo loop making the same SUMO calls, and rollout-pool scaling."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import libsumo
import numpy as np

from sumo_net import DEFAULT_SCENARIO, Case, Dynamics, RolloutPool, Scenario, StopSignEnv
from sumo_net.env import REST_SPEED, SPEED_MODE_UNCHECKED, sumo_args
from sumo_net.rollout import Policy
from sumo_net.scenario import EGO_ID


@dataclass(frozen=True)
class ConstantPedal:
    """A picklable policy that always pushes the pedal to `pedal`."""

    pedal: float

    def __call__(self, obs: np.ndarray, rng: np.random.Generator) -> float:
        return self.pedal


def env_steps_per_second(episodes: int, policy: Policy = ConstantPedal(0.0)) -> tuple[float, int]:
    """Steps per second of StopSignEnv driven by `policy` (its cost included), resets included; and
    the step count. Episodes start at the default 60 km/h."""
    env = StopSignEnv()
    try:
        return _steps_per_second(env, episodes, policy)
    finally:
        env.close()


def vector_steps_per_second(num_envs: int, steps: int, pedal: float = 0.0) -> tuple[float, int]:
    """Car-steps per second of the vector env (`num_envs` egos, constant `pedal`, each ego reset on
    its own by the next-step autoreset, at 30–70 km/h), and the car-steps; one process, one core."""
    from sumo_net.vector_env import StopSignVectorEnv

    with StopSignVectorEnv(num_envs) as venv:
        speeds = np.linspace(30, 70, num_envs) / 3.6
        venv.reset(seed=0, options={"initial_speed": speeds})
        actions = np.full((num_envs, 1), pedal, dtype=np.float32)
        start = time.perf_counter()
        for _ in range(steps):
            venv.step(actions)
        return num_envs * steps / (time.perf_counter() - start), num_envs * steps


def traci_steps_per_second(episodes: int) -> tuple[float, int]:
    """`env_steps_per_second` (constant pedal) of a process's second env, the one on TraCI."""
    first = StopSignEnv()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # the TraCI cost, said once
            second = StopSignEnv()
        try:
            return _steps_per_second(second, episodes, ConstantPedal(0.0))
        finally:
            second.close()
    finally:
        first.close()


def _steps_per_second(env: StopSignEnv, episodes: int, policy: Policy) -> tuple[float, int]:
    action = np.zeros(1, dtype=np.float32)
    rng = np.random.default_rng(0)
    steps = 0
    start = time.perf_counter()
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        done = False
        while not done:
            action[0] = policy(obs, rng)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
            steps += 1
    return steps / (time.perf_counter() - start), steps


def raw_steps_per_second(episodes: int, pedal: float = 0.0) -> tuple[float, int]:
    """The same SUMO calls as the env's reset and step, with no env around them."""
    scenario = Scenario.load(DEFAULT_SCENARIO)
    acceleration = Dynamics(scenario.vehicle).acceleration
    stop, time_limit = scenario.stop.position, scenario.time_limit
    libsumo.start(["sumo", *sumo_args(scenario.sumocfg, 0, 0.1)])
    vehicle, simulation = libsumo.vehicle, libsumo.simulation
    steps = 0
    start = time.perf_counter()
    for episode in range(episodes):
        simulation.load(sumo_args(scenario.sumocfg, episode, 0.1))
        libsumo.simulationStep()
        vehicle.setSpeedMode(EGO_ID, SPEED_MODE_UNCHECKED)
        vehicle.setPreviousSpeed(EGO_ID, 60 / 3.6, 0.0)
        t0 = simulation.getTime()
        x0 = vehicle.getLanePosition(EGO_ID)
        v = 60 / 3.6
        while True:
            vehicle.setAcceleration(EGO_ID, acceleration(pedal, v), 0.1)
            libsumo.simulationStep()
            t = simulation.getTime() - t0
            d_stop = stop - x0 - vehicle.getDistance(EGO_ID)
            v = vehicle.getSpeed(EGO_ID)
            vehicle.getAcceleration(EGO_ID)
            steps += 1
            if d_stop < 0 or v < REST_SPEED or t >= time_limit:
                break
    elapsed = time.perf_counter() - start
    libsumo.close()
    return steps / elapsed, steps


def pool_episodes_per_second(workers: int, episodes: int) -> float:
    """Episodes per second of the rollout pool (pool start-up excluded, one warm-up batch first)."""
    cases = [Case(initial_speed=(30 + 40 * (i % 9) / 8) / 3.6, seed=i) for i in range(episodes)]
    with RolloutPool(workers) as pool:
        pool.run(ConstantPedal(0.0), cases[: 2 * workers])
        start = time.perf_counter()
        pool.run(ConstantPedal(0.0), cases)
        return episodes / (time.perf_counter() - start)


def _rss_mib() -> float:
    """This process's resident memory (MiB), from /proc."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def reset_drift(resets: int = 3000, block: int = 500) -> dict[str, float]:
    """Resets per second in the first and the last `block` of `resets`, and the memory growth between."""
    env = StopSignEnv()
    rates, memory = [], []
    for start in range(0, resets, block):
        begin = time.perf_counter()
        for seed in range(start, start + block):
            env.reset(seed=seed)
        rates.append(block / (time.perf_counter() - begin))
        memory.append(_rss_mib())
    env.close()
    return {
        "resets": resets,
        "first_per_s": rates[0],
        "last_per_s": rates[-1],
        "rss_first_mib": memory[0],
        "rss_last_mib": memory[-1],
    }


def reinforce_iteration_seconds(workers: int, run: Path, iterations: int = 10) -> float:
    """Seconds per REINFORCE iteration (the default config's 50 episodes, here all from 60 km/h, and
    its gradient) from a trained run's expert on its GIRL reward, pool start-up excluded."""
    from dataclasses import replace

    from agent.reinforce import ReinforceConfig, policy_gradient
    from irl.policy import LinearGaussianPolicy
    from irl.reward import Reward

    config = ReinforceConfig()
    policy = replace(LinearGaussianPolicy.load(run / "expert_policy.npz"), sigma=config.sigma)
    reward = Reward.from_girl(run / "girl.json")
    with RolloutPool(workers) as pool:
        pool.run(policy, [Case(60 / 3.6, seed=i) for i in range(2 * workers)])
        start = time.perf_counter()
        for iteration in range(iterations):
            cases = [
                Case(60 / 3.6, seed=1000 * iteration + i) for i in range(config.episodes_per_iteration)
            ]
            policy_gradient(pool.run(policy, cases), policy, reward, config.gamma)
        return (time.perf_counter() - start) / iterations
