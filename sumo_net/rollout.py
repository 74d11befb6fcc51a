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
import os
import pickle
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from functools import partial
from typing import Any, TypeVar

import numpy as np

from sumo_net.cases import Case, Policy, case_seeds
from sumo_net.env import DEFAULT_SCENARIO, StopSignEnv
from sumo_net.env_inputs import STEP_LENGTH
from sumo_net.errors import InputError
from sumo_net.progress import progress_bar
from sumo_net.trajectory import Trajectory
from sumo_net.vector_env import StopSignVectorEnv
from sumo_net.vector_rollout import BATCH_SIZE, can_batch, case_chunks, run_cases

Item = TypeVar("Item")
Result = TypeVar("Result")


def stratified_speeds(low: float, high: float, distinct: int, episodes: int) -> np.ndarray:
    """Start speeds (m/s) of `episodes` episodes: `distinct` speeds evenly spaced over [low, high],
    in that order, an equal share each (the last one short when `distinct` does not divide
    `episodes`). Episodes that share a start can share a policy-gradient baseline (`irl.girl`)."""
    per_speed = -(-episodes // distinct)
    return np.repeat(np.linspace(low, high, distinct), per_speed)[:episodes]


def episode_count(item: Any) -> int:
    """The episodes a work item runs, for progress bars: a batch (a list: cases or evaluation items
    for one vector env) counts each of its elements, any other item one."""
    return len(item) if isinstance(item, list) else 1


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


LostItem = Callable[[Any, str], Any]
"""`on_lost(item, message)`: the result that stands for an item whose worker process died running it."""

_worker_env: StopSignEnv | StopSignVectorEnv | None = None
"""This worker's env: the single env, or the vector env for work wrapped in `OnVectorEnv` (or an
`EnvByItem`'s vector items); one libsumo per process: the kind asked for replaces the other."""
_worker_step_length = STEP_LENGTH
_worker_started: Any = None
"""The pool's queue of the items its workers start (their indices): after a worker dies, the items
started but unfinished are the ones it may have been running."""
_worker_in_call = False
"""Whether this worker runs an item now (`_call_in_worker`): then it is sending nothing to the pool."""
_worker_stopping = False
"""Set by SIGTERM: the worker runs no further item."""
SEND_GRACE_S = 1.0
"""How long (s) a worker told to stop outside an item waits before it exits: a result it is sending
ends first (one cut in the middle would leave the pool's reader waiting for its rest for ever)."""


def _init_worker(step_length: float, started: Any, parent: int) -> None:
    """Set up a worker process: its env's step length (s), its env closed when it exits, and its end
    when its parent's comes (`parent`: the pool's process id, given by the pool rather than read
    here, where the parent may already be gone: then the worker ends at once).

    Ctrl-C reaches every process of the terminal's group; the workers ignore it (here, and from their
    start: `_sigint_ignored`) so that the parent alone stops the pool (`RolloutPool.close`). SIGTERM
    (from the parent's pool, from `_exit_when_orphaned`, or from outside) ends a worker, its env
    closed first (`_exit_on_sigterm`).
    """
    global _worker_step_length, _worker_started
    _worker_step_length = step_length
    _worker_started = started
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    atexit.register(_close_worker_env)
    threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True).start()


def _exit_on_sigterm(signum: int, _frame: Any) -> None:
    """A worker's SIGTERM handler: close its env (its SUMO and driver files) and exit, with the code
    of a process ended by the signal; at once in an item, else after `SEND_GRACE_S` (from a thread
    of its own: the worker may be idle, or sending a result). A task never sees it: the executor's
    worker loop would catch an exception, send it to the parent as the task's result, and go on."""
    global _worker_stopping
    _worker_stopping = True
    if _worker_in_call:
        _exit_now()
    threading.Timer(SEND_GRACE_S, _exit_now).start()


def _exit_now() -> None:
    _close_worker_env()
    os._exit(128 + signal.SIGTERM)


def _exit_when_orphaned(parent: int, every_s: float = 0.5, grace_s: float = 5.0) -> None:
    """End this worker once its parent is gone: a parent killed outright (SIGKILL) never closes its
    pool, and its workers would wait on their queue for ever, each holding a SUMO. It sends itself
    SIGTERM (handled in the main thread, between two SUMO calls), and exits outright if the main
    thread has not ended it within `grace_s` (s)."""
    while os.getppid() == parent:
        time.sleep(every_s)
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(grace_s)
    os._exit(1)


@dataclass(frozen=True)
class OnVectorEnv:
    """Work that runs on a worker's vector env (`BATCH_SIZE` egos, DISABLED autoreset) instead of its
    single env: `fn(venv, item)`."""

    fn: Callable[[StopSignVectorEnv, Any], Any]

    def __call__(self, env: StopSignVectorEnv, item: Any) -> Any:
        return self.fn(env, item)


@dataclass(frozen=True)
class EnvByItem:
    """Work whose items each pick their env: `on_vector(venv, item)` on the vector env (as
    `OnVectorEnv`) for an item that `vector(item)` picks, else `on_single(env, item)`. One `map` then
    runs both kinds, each worker switching env when the kind changes (a new SUMO: put each kind's
    items together)."""

    vector: Callable[[Any], bool]
    on_vector: Callable[[StopSignVectorEnv, Any], Any]
    on_single: Callable[[StopSignEnv, Any], Any]

    def __call__(self, env: Any, item: Any) -> Any:
        return (self.on_vector if self.vector(item) else self.on_single)(env, item)


def env_for(
    fn: Callable, env: StopSignEnv | StopSignVectorEnv | None, step_length: float, item: Any = None
) -> StopSignEnv | StopSignVectorEnv:
    """The env `fn` runs `item` on (the vector env for `OnVectorEnv`, and for `EnvByItem`'s vector
    items): `env` when it is of that kind, else a new one (`env` closed first, freeing this process's
    libsumo for it)."""
    vector = isinstance(fn, OnVectorEnv) or (isinstance(fn, EnvByItem) and fn.vector(item))
    if env is not None and isinstance(env, StopSignVectorEnv) == vector:
        return env
    if env is not None:
        env.close()
    if vector:
        return StopSignVectorEnv(BATCH_SIZE, step_length=step_length, autoreset_mode="Disabled")
    return StopSignEnv(step_length=step_length)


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


@contextlib.contextmanager
def sigterm_deferred() -> Iterator[None]:
    """Hold a SIGTERM that comes meanwhile, and deliver it on leaving (from the main thread only;
    elsewhere nothing changes).

    The command's SIGTERM raises `Terminated` wherever the main thread is. Raised inside the executor's
    start-up, between a worker's spawn and its registration, it would leave that worker unknown to
    `close`: alive after this process, failing with a traceback on the semaphores it went to read.
    Delivered after, every worker is registered and `close(terminate=True)` ends them all.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    previous = signal.signal(signal.SIGTERM, lambda signum, _frame: held.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)
        if held:
            signal.raise_signal(signal.SIGTERM)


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


def _call_in_worker(fn: Callable[[StopSignEnv, Any], Any], item: Any, index: int = -1) -> Any:
    """Run `fn(env, item)` with this worker process's env (created on first use); `index` (≥ 0) goes
    to the pool's queue of started items first.

    Any exception goes back to the parent: as itself when it pickles, else as `_portable`'s stand-in
    (chained to the original, whose traceback the parent then shows as the remote traceback).
    """
    global _worker_env, _worker_in_call
    if index >= 0 and _worker_started is not None:
        _worker_started.put(index)
    _worker_in_call = True
    try:
        if _worker_stopping:
            _exit_now()
        _worker_env = env_for(fn, _worker_env, _worker_step_length, item)
        return fn(_worker_env, item)
    except Exception as error:
        stand_in = _portable(error)
        if stand_in is error:
            raise
        raise stand_in from error
    finally:
        _worker_in_call = False


class RolloutPool:
    """A pool of worker processes, each holding one StopSignEnv, that runs whole episodes.

    `workers=0` runs in this process (handy for debugging; it needs this process's SUMO to be free).
    Use as a context manager, or call `close()`. A worker's exception is raised by `map` (noted with
    the item it came from); a worker that dies (killed, out of memory) raises `WorkerError`, or, with
    `on_lost`, fails its item alone (`sumo_net.pools` makes this pool or a `RayPool` by the backend).
    """

    def __init__(self, workers: int = 2, step_length: float = STEP_LENGTH) -> None:
        if workers < 0:
            raise ValueError("workers must be ≥ 0")
        self.workers = workers
        self.step_length = step_length
        self._local: StopSignEnv | StopSignVectorEnv | None = None
        self._executor: ProcessPoolExecutor | None = None
        self._started: Any = None
        self._abandoned: list[Future] = []
        if workers > 0:
            self._started = multiprocessing.get_context("spawn").SimpleQueue()
            try:
                self._start_executor()
            except BaseException:  # a signal while they start (SIGTERM, Ctrl-C): none is left
                self.close(terminate=True)
                raise

    def _start_executor(self) -> None:
        """Start the worker processes (all at once, rather than on demand)."""
        self._executor = ProcessPoolExecutor(
            self.workers,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(self.step_length, self._started, os.getpid()),
        )
        with _sigint_ignored(), sigterm_deferred():
            for _ in range(self.workers):
                self._executor.submit(_start_worker)

    def map(
        self,
        fn: Callable[[StopSignEnv, Item], Result],
        items: Sequence[Item],
        progress: str | None = None,
        on_lost: LostItem | None = None,
    ) -> list[Result]:
        """`[fn(env, item) for item in items]`, each call in some worker's env; results in order.

        `fn` must be picklable (a module-level function or a `functools.partial` of one). The first
        failure is raised here; its items still queued are cancelled before the pool runs others
        (`_cancel_abandoned`). With `on_lost`, a worker that dies fails only the item it ran
        (`_map_settled`), whose result is `on_lost(item, message)`.
        """
        self._cancel_abandoned()
        total = sum(map(episode_count, items))
        if on_lost is not None and self._executor is not None:
            with progress_bar(total, progress, "ep", disable=progress is None) as bar:
                return self._map_settled(fn, items, on_lost, bar)
        results: list[Result] = []
        futures: list[Future] = []
        bar = progress_bar(total, progress, "ep", disable=progress is None)
        try:
            calls: Iterable[Result]
            if self._executor is None:
                calls = (self._call_here(fn, item) for item in items)
            else:
                call = partial(_call_in_worker, fn)
                futures = [self._executor.submit(call, item) for item in items]
                calls = (future.result() for future in futures)
            for result in calls:
                bar.update(episode_count(items[len(results)]))
                results.append(result)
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
            self._abandoned = futures
            bar.close()
        return results

    def _call_here(self, fn: Callable, item: Any) -> Any:
        """`fn(env, item)` on this process's env (`workers = 0`)."""
        self._local = env_for(fn, self._local, self.step_length, item)
        return fn(self._local, item)

    def _map_settled(
        self, fn: Callable, items: Sequence[Item], on_lost: LostItem, bar: Any
    ) -> list[Result]:
        """`map` where a dead worker fails one item: after a break, the items that were running (the
        suspects: started, unfinished) run again one at a time in fresh workers; one that kills its
        worker alone is lost. The rest then go on in parallel. Costs at most `workers` serial
        episodes per death."""
        results: dict[int, Any] = {}
        todo = list(range(len(items)))
        while todo:
            suspects = self._run_indices(fn, items, todo, results, bar)
            for index in suspects:
                if self._run_indices(fn, items, [index], results, bar):
                    message = "its rollout worker process died running it (killed, out of memory)"
                    results[index] = on_lost(items[index], message)
                    bar.update(episode_count(items[index]))
            todo = [index for index in todo if index not in results]
        return [results[index] for index in range(len(items))]

    def _run_indices(
        self, fn: Callable, items: Sequence[Any], indices: list[int], results: dict[int, Any], bar: Any
    ) -> list[int]:
        """Run `items[i]` for each of `indices` into `results`; after a dead worker, restart the
        workers and return the items that were running (empty when none died)."""
        assert self._executor is not None
        call = partial(_call_in_worker, fn)
        futures = {index: self._executor.submit(call, items[index], index) for index in indices}
        broken = False
        for index, future in futures.items():
            try:
                results[index] = future.result()
                bar.update(episode_count(items[index]))
            except BrokenProcessPool:
                broken = True
            except Exception as error:
                self._abandoned = list(futures.values())
                error.add_note(f"raised by rollout item {index}: {repr(items[index])[:200]}")
                raise
        if not broken:
            return []
        started = set()
        while not self._started.empty():
            started.add(self._started.get())
        self._restart()
        suspects = [index for index in indices if index not in results and index in started]
        if not suspects:
            raise WorkerError("the rollout worker processes died before running any item")
        return suspects

    def _restart(self) -> None:
        """New worker processes in place of a broken pool's."""
        assert self._executor is not None
        self._executor.shutdown(wait=True, cancel_futures=True)
        while not self._started.empty():
            self._started.get()
        self._start_executor()

    def run(
        self, policy: Policy, cases: Sequence[Case], progress: str | None = None
    ) -> list[Trajectory]:
        """Run `policy` on every case; the trajectories come back in the order of `cases`.

        A batch policy (`sumo_net.vector_rollout.BatchPolicy`) runs as one batch of cases per worker,
        on its vector env; any other one episode at a time. Either way each case's trajectory is the
        one `run_episode` gives it."""
        if can_batch(policy):
            work = OnVectorEnv(partial(run_cases, policy=policy))
            chunks = self.map(work, case_chunks(cases, max(self.workers, 1)), progress)
            return [trajectory for chunk in chunks for trajectory in chunk]
        return self.map(partial(run_episode, policy=policy), cases, progress)

    def close(self, terminate: bool = False) -> None:
        """End the workers: once they finish their running items, or at once with `terminate`
        (SIGTERM: each closes its env and exits, `_exit_on_sigterm`), as when the pool is left by an
        exception (a failed item, Ctrl-C, the command's own SIGTERM), whose results nobody waits for.

        A signal that interrupts the wait (the command's SIGTERM, Ctrl-C) ends them at once too.
        Else they would outlive the command: CPython 3.11 marks a thread whose `join` a signal
        interrupted as stopped (CPython issue 90882), so nothing at exit waits for the executor's
        thread or its workers, and a worker still starting fails with a traceback on the semaphores
        (`multiprocessing` unlinks them at exit) it went to read.
        """
        if self._executor is not None:
            if terminate:
                self._terminate_workers()
            else:
                self._cancel_abandoned()
            try:
                self._executor.shutdown(wait=True, cancel_futures=True)
            except BaseException:
                self._terminate_workers()
                raise
            finally:
                self._executor = None
        if self._local is not None:
            self._local.close()
            self._local = None

    def _cancel_abandoned(self) -> None:
        """Cancel the queued items of the last `map`, when it failed. Not at once: cancelled items
        still queued make the executor's own thread fail (`InvalidStateError`, CPython 3.11) if a
        worker then dies, and a pool left by the failure (`__exit__`) ends its workers instead."""
        for future in self._abandoned:
            future.cancel()
        self._abandoned = []

    def _terminate_workers(self, wait_s: float = 5.0) -> None:
        """SIGTERM to every worker process, then SIGKILL to any still there after `wait_s` (s)."""
        assert self._executor is not None
        processes = list((self._executor._processes or {}).values())
        for process in processes:
            with contextlib.suppress(ProcessLookupError, ValueError):  # gone, or never started
                process.terminate()
        deadline = time.monotonic() + wait_s
        for process in processes:
            with contextlib.suppress(ValueError, AssertionError):
                process.join(max(0.0, deadline - time.monotonic()))
                if process.is_alive():
                    process.kill()
                    process.join()

    def __enter__(self) -> RolloutPool:
        return self

    def __exit__(self, exc_type: type | None, *exc: object) -> None:
        self.close(terminate=exc_type is not None)
