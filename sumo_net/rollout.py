"""Whole episodes in worker processes, each with its own SUMO (libsumo runs one simulation per process).

Workers run whole episodes and send back arrays: stepping a libsumo env across processes one step at a
time is bound by messages (DESIGN.md measured 1.02× for 2 workers). Every case carries its own seed, from
which both SUMO's seed and the policy's noise are derived, so results do not depend on the number of
workers or on which worker ran which case.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from functools import partial
from typing import Any, Protocol, TypeVar

import numpy as np
from tqdm import tqdm

from sumo_net.env import DEFAULT_SCENARIO, StopSignEnv
from sumo_net.trajectory import Trajectory

Item = TypeVar("Item")
Result = TypeVar("Result")


@dataclass(frozen=True)
class Case:
    """One episode to run: a scenario (folder or .sumocfg; None = the default road), a start, a seed."""

    initial_speed: float
    """Initial speed (m/s)."""
    seed: int
    scenario: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class Policy(Protocol):
    """A picklable policy: observation (`sumo_net.OBS_FIELDS`) and a noise generator → pedal."""

    def __call__(self, obs: np.ndarray, rng: np.random.Generator) -> float: ...


def stratified_speeds(low: float, high: float, distinct: int, episodes: int) -> np.ndarray:
    """Start speeds (m/s) of `episodes` episodes: `distinct` speeds evenly spaced over [low, high],
    in that order, an equal share each (the last one short when `distinct` does not divide
    `episodes`). Episodes that share a start can share a policy-gradient baseline (`irl.girl`)."""
    per_speed = -(-episodes // distinct)
    return np.repeat(np.linspace(low, high, distinct), per_speed)[:episodes]


def case_seeds(case: Case) -> tuple[int, np.random.Generator]:
    """The env's reset seed and the policy's generator for a case: independent streams of its seed."""
    env_seq, policy_seq = np.random.SeedSequence(case.seed).spawn(2)
    return int(env_seq.generate_state(1)[0]), np.random.default_rng(policy_seq)


def run_episode(env: StopSignEnv, case: Case, policy: Policy) -> Trajectory:
    """Run `policy` for one whole episode of `case` on `env` and return it as arrays."""
    env_seed, rng = case_seeds(case)
    scenario = case.scenario if case.scenario is not None else DEFAULT_SCENARIO
    options = {"initial_speed": case.initial_speed, "scenario": scenario}
    obs, info = env.reset(seed=env_seed, options=options)
    states = [env.state_values]
    pedals = []
    action = np.zeros(1, dtype=np.float32)
    while True:
        pedal = float(policy(obs, rng))
        action[0] = pedal
        obs, _, terminated, truncated, info = env.step(action)
        pedals.append(pedal)
        states.append(env.state_values)
        if terminated or truncated:
            break
    return Trajectory.from_steps(states, pedals, info, case.as_dict())


_worker_env: StopSignEnv | None = None
_worker_step_length = 0.1


def _init_worker(step_length: float) -> None:
    global _worker_step_length
    _worker_step_length = step_length


def _call_in_worker(fn: Callable[[StopSignEnv, Any], Any], item: Any) -> Any:
    """Run `fn(env, item)` with this worker process's env (created on first use)."""
    global _worker_env
    if _worker_env is None:
        _worker_env = StopSignEnv(step_length=_worker_step_length)
    return fn(_worker_env, item)


class RolloutPool:
    """A pool of worker processes, each holding one StopSignEnv, that runs whole episodes.

    `workers=0` runs in this process (handy for debugging; it needs this process's SUMO to be free).
    Use as a context manager, or call `close()`.
    """

    def __init__(self, workers: int = 2, step_length: float = 0.1) -> None:
        if workers < 0:
            raise ValueError("workers must be ≥ 0")
        self.workers = workers
        self.step_length = step_length
        self._local: StopSignEnv | None = None
        self._pool = None
        if workers > 0:
            context = multiprocessing.get_context("spawn")
            self._pool = context.Pool(workers, initializer=_init_worker, initargs=(step_length,))

    def map(
        self,
        fn: Callable[[StopSignEnv, Item], Result],
        items: Sequence[Item],
        progress: str | None = None,
    ) -> list[Result]:
        """`[fn(env, item) for item in items]`, each call in some worker's env; results in order.

        `fn` must be picklable (a module-level function or a `functools.partial` of one).
        """
        calls: Iterable[Result]
        if self._pool is None:
            if self._local is None:
                self._local = StopSignEnv(step_length=self.step_length)
            calls = (fn(self._local, item) for item in items)
        else:
            calls = self._pool.imap(partial(_call_in_worker, fn), items, chunksize=1)
        bar = tqdm(calls, total=len(items), desc=progress, unit="ep", disable=progress is None)
        return list(bar)

    def run(
        self, policy: Policy, cases: Sequence[Case], progress: str | None = None
    ) -> list[Trajectory]:
        """Run `policy` on every case; the trajectories come back in the order of `cases`."""
        return self.map(partial(run_episode, policy=policy), cases, progress)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None
        if self._local is not None:
            self._local.close()
            self._local = None

    def __enter__(self) -> RolloutPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
