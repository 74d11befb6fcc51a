"""Whole episodes in worker processes, each with its own SUMO (libsumo runs one simulation per process).

Workers run whole episodes and send back arrays: stepping a libsumo env across processes one step at a
time is bound by messages (a prototype gained next to nothing from 2 workers). Every case carries its own
seed, from which both SUMO's seed and the policy's noise are derived, so results do not depend on the
number of workers or on which worker ran which case.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import pickle
import signal
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from functools import partial
from typing import Any, Protocol, TypeVar

import numpy as np

from sumo_net.env import DEFAULT_SCENARIO, StopSignEnv
from sumo_net.errors import InputError
from sumo_net.progress import progress_bar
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


class WorkerError(RuntimeError):
    """A rollout worker failed in a way its own exception cannot carry to the parent: the exception
    does not pickle (its type name and message come instead), or the worker process died."""


_worker_env: StopSignEnv | None = None
_worker_step_length = 0.1


def _init_worker(step_length: float) -> None:
    """Set up a worker process: its env's step length (s), and its env closed when it exits.

    Ctrl-C reaches every process of the terminal's group; the workers ignore it (here, and from their
    start: `_sigint_ignored`) so that the parent alone stops the pool: it cancels what is queued and
    lets the running episodes finish.
    """
    global _worker_step_length
    _worker_step_length = step_length
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    atexit.register(_close_worker_env)


def _close_worker_env() -> None:
    if _worker_env is not None:
        _worker_env.close()


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT in this process meanwhile (from the main thread only; elsewhere nothing changes).

    A process started meanwhile ignores it from its first instruction on (an ignored signal stays
    ignored across exec, and Python then installs no KeyboardInterrupt handler): a Ctrl-C while the
    workers import does not print their tracebacks.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL if previous is None else previous)


def _start_worker() -> None:
    """Nothing: one call per worker makes the executor (which starts workers on demand) start all now."""


def _portable(error: Exception) -> Exception:
    """`error` itself if it survives a pickle round trip to the parent, else a picklable stand-in with
    its type name and message (an `InputError` stays one, so the CLI still reports it in one line)."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:
        message = f"{type(error).__name__}: {error}"
        return InputError(str(error)) if isinstance(error, InputError) else WorkerError(message)


def _call_in_worker(fn: Callable[[StopSignEnv, Any], Any], item: Any) -> Any:
    """Run `fn(env, item)` with this worker process's env (created on first use).

    Any exception goes back to the parent: as itself when it pickles, else as `_portable`'s stand-in
    (chained to the original, whose traceback the parent then shows as the remote traceback).
    """
    global _worker_env
    try:
        if _worker_env is None:
            _worker_env = StopSignEnv(step_length=_worker_step_length)
        return fn(_worker_env, item)
    except Exception as error:
        stand_in = _portable(error)
        if stand_in is error:
            raise
        raise stand_in from error


class RolloutPool:
    """A pool of worker processes, each holding one StopSignEnv, that runs whole episodes.

    `workers=0` runs in this process (handy for debugging; it needs this process's SUMO to be free).
    Use as a context manager, or call `close()`. A worker's exception is raised by `map` (noted with
    the item it came from); a worker that dies (killed, out of memory) raises `WorkerError`.
    """

    def __init__(self, workers: int = 2, step_length: float = 0.1) -> None:
        if workers < 0:
            raise ValueError("workers must be ≥ 0")
        self.workers = workers
        self.step_length = step_length
        self._local: StopSignEnv | None = None
        self._executor: ProcessPoolExecutor | None = None
        if workers > 0:
            self._executor = ProcessPoolExecutor(
                workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker,
                initargs=(step_length,),
            )
            with _sigint_ignored():
                for _ in range(workers):
                    self._executor.submit(_start_worker)

    def map(
        self,
        fn: Callable[[StopSignEnv, Item], Result],
        items: Sequence[Item],
        progress: str | None = None,
    ) -> list[Result]:
        """`[fn(env, item) for item in items]`, each call in some worker's env; results in order.

        `fn` must be picklable (a module-level function or a `functools.partial` of one). The first
        failure cancels the items not yet started and is raised here.
        """
        results: list[Result] = []
        futures: list[Future] = []
        bar = progress_bar(len(items), progress, "ep", disable=progress is None)
        try:
            calls: Iterable[Result]
            if self._executor is None:
                if self._local is None:
                    self._local = StopSignEnv(step_length=self.step_length)
                calls = (fn(self._local, item) for item in items)
            else:
                call = partial(_call_in_worker, fn)
                futures = [self._executor.submit(call, item) for item in items]
                calls = (future.result() for future in futures)
            for result in calls:
                results.append(result)
                bar.update()
        except BrokenProcessPool as error:
            raise WorkerError(
                f"a rollout worker process died (killed, out of memory, or its start failed) with "
                f"{len(results)} of {len(items)} items done"
            ) from error
        except Exception as error:
            if len(results) < len(items):
                item = repr(items[len(results)])[:200]
                error.add_note(f"raised by rollout item {len(results)}: {item}")
            raise
        finally:
            for future in futures:
                future.cancel()
            bar.close()
        return results

    def run(
        self, policy: Policy, cases: Sequence[Case], progress: str | None = None
    ) -> list[Trajectory]:
        """Run `policy` on every case; the trajectories come back in the order of `cases`."""
        return self.map(partial(run_episode, policy=policy), cases, progress)

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None
        if self._local is not None:
            self._local.close()
            self._local = None

    def __enter__(self) -> RolloutPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
