"""`RayPool`: `RolloutPool`'s interface on Ray actors, each owning one StopSignEnv (libsumo runs one
simulation per process, and every actor is a process of its own).

The work items are the local pool's (`fn(env, item)`, whole episodes), so the results are the same for
the same seeds. Each actor keeps `IN_FLIGHT` calls queued, so it never waits for the driver between two
episodes. An actor that dies (killed, out of memory) is replaced and the calls queued behind the one it
was running run again; that one is the local pool's suspect: with `on_lost` it runs once more, and is
lost (`on_lost`'s result) only if its actor dies again (without `on_lost`: `WorkerError` at once).
"""

from __future__ import annotations

import importlib.util
import os
import signal
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any, TypeVar

from sumo_net.env import StopSignEnv
from sumo_net.env_inputs import STEP_LENGTH
from sumo_net.errors import InputError
from sumo_net.progress import progress_bar
from sumo_net.rollout import Case, LostItem, Policy, WorkerError, run_episode, sigterm_deferred
from sumo_net.trajectory import Trajectory

Item = TypeVar("Item")
Result = TypeVar("Result")

IN_FLIGHT = 2
"""Calls queued on each actor: the next episode is there when one ends."""
CLOSE_WAIT_S = 30.0
"""How long (s) a normal `close` waits for the actors to close their envs before killing them."""
WAIT_SLICE_S = 0.5
"""The longest (s) one `ray.wait` of the pool lasts: a SIGTERM is held over it and delivered after."""


def _wait(refs: list[Any], num_returns: int, timeout_s: float | None = None) -> list[Any]:
    """The first `num_returns` of `refs` that are ready (fewer if `timeout_s`, s, passes first).

    Waited for in slices of `WAIT_SLICE_S`, each with a SIGTERM held and delivered after it
    (`sumo_net.rollout.sigterm_deferred`): Ray runs the Python signal handlers inside its wait, and
    the command's SIGTERM handler, which raises, came back from Ray 2.61 only once a call ended (an
    episode, minutes on a long road), and then as a `SystemError` ("returned a result with an
    exception set"), which the pool took for a failed item: a traceback, exit code 1 rather than
    143, fresh actors started. Ctrl-C's KeyboardInterrupt Ray raises at once by itself."""
    import ray

    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while True:
        left = WAIT_SLICE_S if deadline is None else min(WAIT_SLICE_S, deadline - time.monotonic())
        with sigterm_deferred():
            ready, _ = ray.wait(refs, num_returns=num_returns, timeout=max(0.0, left))
        if len(ready) == num_returns or (deadline is not None and time.monotonic() >= deadline):
            return ready


class EpisodeActor:
    """One Ray actor's env (created on first use) and the calls run on it."""

    def __init__(self, step_length: float) -> None:
        self.step_length = step_length
        self.env: StopSignEnv | None = None

    def ready(self) -> int:
        return os.getpid()

    def call(self, fn: Callable[[StopSignEnv, Any], Any], item: Any) -> Any:
        if self.env is None:
            self.env = StopSignEnv(step_length=self.step_length)
        return fn(self.env, item)

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None


RAY_CLIENT_MISSING = "pip install 'ray[client]'"
CONNECT_TIMEOUT_S = 10.0
"""How long (s) a Ray address may take to answer a TCP connection before `connect` gives up (Ray's
own attempts at an address where nothing answers last minutes)."""


def connect(address: str, workers: int) -> int:
    """Join (or start, for address "") Ray; the number of actors to use: `workers`, at most the CPUs
    the cluster has (an actor takes one CPU, and more would wait forever for one).

    An address that cannot be joined is `InputError` (`check_address`), as is Ray's own refusal.
    Ray's SIGTERM handler, which `ray.init` puts in place of the command's, is put back (the
    command's stops its pools: `apprentice.cli.main`)."""
    import ray

    if not ray.is_initialized():
        check_address(address)
        sigterm = signal.getsignal(signal.SIGTERM)
        local = {"num_cpus": max(workers, os.cpu_count() or 1)} if not address else {}
        try:
            ray.init(address=address or None, include_dashboard=False, logging_level="warning", **local)
        except (ConnectionError, ValueError, RuntimeError) as error:  # Ray's refusals: one line
            raise _address_error(address, error) from error
        finally:
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGTERM, sigterm)
    return max(1, min(workers, int(ray.cluster_resources().get("CPU", 1))))


def _address_error(address: str, error: Exception) -> InputError:
    return InputError(f"Ray address {address!r}: {' '.join(str(error).split())}")


def check_address(address: str) -> None:
    """`InputError`, one line naming `address`, unless a Ray cluster there answers a TCP connection
    within `CONNECT_TIMEOUT_S` (Ray's own attempts where nothing answers last minutes): "" starts
    one, nothing to check; "auto" is the one `ray start` recorded here (none: Ray's error); a
    HOST:PORT, or ray://HOST:PORT, which needs Ray's client first."""
    if not address:
        return
    try:
        host, port = _host_port(address)
        socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
    except OSError as error:  # the socket's own (an errno), or `_host_port`'s or Ray's refusal
        if not isinstance(error, ConnectionError) or error.errno is not None:
            reason = error.strerror or f"no answer within {CONNECT_TIMEOUT_S:.0f} s"
            error = ConnectionError(f"nothing answers at {host}:{port} ({reason}): no Ray cluster")
        raise _address_error(address, error) from error
    except ValueError as error:
        raise _address_error(address, error) from error


def _host_port(address: str) -> tuple[str, int]:
    """The host and TCP port a Ray address names ("auto": the cluster `ray start` recorded here)."""
    from ray._private.services import canonicalize_bootstrap_address

    client = address.startswith("ray://")
    if client and importlib.util.find_spec("grpc") is None:
        raise ConnectionError(f"ray:// needs Ray's client: {RAY_CLIENT_MISSING}")
    host_port = address.removeprefix("ray://") if client else canonicalize_bootstrap_address(address)
    host, _, port = (host_port or "").rpartition(":")
    if not host or not port.isdigit():
        raise ValueError("not auto, HOST:PORT or ray://HOST:PORT")
    return host, int(port)


class RayPool:
    """`workers` Ray actors, each with one StopSignEnv, running whole episodes (`RolloutPool`'s
    interface: `map`, `run`, `close`, a context manager, `workers`, `step_length`)."""

    def __init__(self, workers: int = 2, step_length: float = STEP_LENGTH, address: str = "") -> None:
        import ray

        if workers < 1:
            raise ValueError("a RayPool needs workers ≥ 1")
        self.workers = connect(address, workers)
        self.step_length = step_length
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0)(EpisodeActor)
        self._actors = [self._new_actor() for _ in range(self.workers)]
        started = [actor.ready.remote() for actor in self._actors]
        try:
            _wait(started, len(started))  # all up (one dead already: `map` replaces it)
        except BaseException:  # a signal while they start: no `__exit__` will end them
            self.close(terminate=True)
            raise

    def _new_actor(self) -> Any:
        return self._actor_class.remote(self.step_length)

    def map(
        self,
        fn: Callable[[StopSignEnv, Item], Result],
        items: Sequence[Item],
        progress: str | None = None,
        on_lost: LostItem | None = None,
    ) -> list[Result]:
        """`[fn(env, item) for item in items]` on the actors; results in order. The first exception
        is raised here (noted with its item); an actor that dies raises `WorkerError`, or with
        `on_lost` fails its item alone, if it dies running it twice: its result is then
        `on_lost(item, message)`."""
        import ray

        fn_ref = ray.put(fn)
        results: dict[int, Any] = {}
        todo = deque(range(len(items)))
        suspects: set[int] = set()
        queued: dict[Any, deque] = {actor: deque() for actor in self._actors}
        with progress_bar(len(items), progress, "ep", disable=progress is None) as bar:
            try:
                while len(results) < len(items):
                    self._fill(queued, todo, fn_ref, items)
                    heads = [calls[0][1] for calls in queued.values() if calls]  # running calls
                    [ready] = _wait(heads, 1)
                    actor = next(a for a, calls in queued.items() if calls and calls[0][1] == ready)
                    index, _ = queued[actor].popleft()
                    try:
                        with sigterm_deferred():  # ready: at once
                            results[index] = ray.get(ready)
                    except ray.exceptions.RayActorError as error:
                        self._replace(actor, queued, todo)
                        if on_lost is None:
                            message = f"a Ray rollout actor died (killed, out of memory): {error}"
                            raise WorkerError(message) from error
                        if index not in suspects:  # it may have died of something else: again
                            suspects.add(index)
                            todo.appendleft(index)
                            continue
                        message = "its Ray rollout actor died running it twice (killed, out of memory)"
                        results[index] = on_lost(items[index], message)
                    bar.update()
            except Exception as error:
                self._replace_actors()
                if len(results) < len(items) and not isinstance(error, WorkerError):
                    error.add_note(f"raised by a rollout item of {len(items)} (done: {len(results)})")
                raise
        return [results[index] for index in range(len(items))]

    @staticmethod
    def _fill(queued: dict[Any, deque], todo: deque, fn_ref: Any, items: Sequence[Any]) -> None:
        """Queue the next items on the actors, up to `IN_FLIGHT` calls each."""
        for actor, calls in queued.items():
            while todo and len(calls) < IN_FLIGHT:
                index = todo.popleft()
                calls.append((index, actor.call.remote(fn_ref, items[index])))

    def _replace(self, actor: Any, queued: dict[Any, deque], todo: deque) -> None:
        """A dead actor: replace it and queue the calls waiting behind its running one again (an
        actor runs its calls in order: the first was running)."""
        todo.extendleft(index for index, _ in reversed(queued.pop(actor)))
        replacement = self._new_actor()
        self._actors[self._actors.index(actor)] = replacement
        queued[replacement] = deque()

    def _replace_actors(self) -> None:
        """Fresh actors in place of those still busy with the calls of a failed `map` (ended at once:
        nobody waits for those calls' results)."""
        self.close(terminate=True)
        self._actors = [self._new_actor() for _ in range(self.workers)]

    def run(
        self, policy: Policy, cases: Sequence[Case], progress: str | None = None
    ) -> list[Trajectory]:
        """Run `policy` on every case; the trajectories come back in the order of `cases`."""
        return self.map(partial(run_episode, policy=policy), cases, progress)

    def close(self, terminate: bool = False) -> None:
        """Close the actors' envs and end the actors: once they finish their queued calls (at most
        `CLOSE_WAIT_S`), or at once with `terminate`, as when the pool is left by an exception (a
        failed item, Ctrl-C, the command's SIGTERM) whose results nobody waits for (before: Ctrl-C
        waited `CLOSE_WAIT_S` for episodes nobody wanted). A signal that interrupts the wait ends them
        at once too. Ray itself stays up for the command's next pool, and shuts down when the
        command exits."""
        import ray

        try:
            if self._actors and not terminate:  # an actor dead or stuck: killed below
                _wait([actor.close.remote() for actor in self._actors], len(self._actors), CLOSE_WAIT_S)
        finally:
            for actor in self._actors:
                ray.kill(actor)
            self._actors = []

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, exc_type: type | None, *exc: object) -> None:
        self.close(terminate=exc_type is not None)
