"""`RayPool`: `RolloutPool`'s interface on Ray actors, each owning one StopSignEnv (libsumo runs one
simulation per process, and every actor is a process of its own).

The work items are the local pool's (`fn(env, item)`, whole episodes), so the results are the same for
the same seeds. Each actor keeps `IN_FLIGHT` calls queued, so it never waits for the driver between two
episodes. An actor that dies (killed, out of memory) is replaced; the call it was running is lost
(`WorkerError`, or `on_lost`'s result), and the calls queued behind it run again on another actor.
"""

from __future__ import annotations

import contextlib
import os
from collections import deque
from collections.abc import Callable, Sequence
from functools import partial
from typing import Any, TypeVar

from sumo_net.env import StopSignEnv
from sumo_net.progress import progress_bar
from sumo_net.rollout import Case, LostItem, Policy, WorkerError, run_episode
from sumo_net.trajectory import Trajectory

Item = TypeVar("Item")
Result = TypeVar("Result")

IN_FLIGHT = 2
"""Calls queued on each actor: the next episode is there when one ends."""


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


def connect(address: str, workers: int) -> int:
    """Join (or start, for address "") Ray; the number of actors to use: `workers`, at most the CPUs
    the cluster has (an actor takes one CPU, and more would wait forever for one)."""
    import ray

    if not ray.is_initialized():
        local = {"num_cpus": max(workers, os.cpu_count() or 1)} if not address else {}
        ray.init(address=address or None, include_dashboard=False, logging_level="warning", **local)
    return max(1, min(workers, int(ray.cluster_resources().get("CPU", 1))))


class RayPool:
    """`workers` Ray actors, each with one StopSignEnv, running whole episodes (`RolloutPool`'s
    interface: `map`, `run`, `close`, a context manager, `workers`, `step_length`)."""

    def __init__(self, workers: int = 2, step_length: float = 0.1, address: str = "") -> None:
        import ray

        if workers < 1:
            raise ValueError("a RayPool needs workers ≥ 1")
        self.workers = connect(address, workers)
        self.step_length = step_length
        self._actor_class = ray.remote(num_cpus=1, max_restarts=0)(EpisodeActor)
        self._actors = [self._new_actor() for _ in range(self.workers)]
        ray.get([actor.ready.remote() for actor in self._actors])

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
        `on_lost` fails its item alone: its result is `on_lost(item, message)`."""
        import ray

        fn_ref = ray.put(fn)
        results: dict[int, Any] = {}
        todo = deque(range(len(items)))
        queued: dict[Any, deque] = {actor: deque() for actor in self._actors}
        with progress_bar(len(items), progress, "ep", disable=progress is None) as bar:
            try:
                while len(results) < len(items):
                    self._fill(queued, todo, fn_ref, items)
                    refs = [ref for calls in queued.values() for _, ref in calls]
                    [ready], _ = ray.wait(refs, num_returns=1)
                    actor = next(a for a, calls in queued.items() if calls and calls[0][1] == ready)
                    index, _ = queued[actor].popleft()
                    try:
                        results[index] = ray.get(ready)
                    except ray.exceptions.RayActorError as error:
                        results[index] = self._lost(actor, queued, todo, items[index], on_lost, error)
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

    def _lost(
        self,
        actor: Any,
        queued: dict[Any, deque],
        todo: deque,
        item: Any,
        on_lost: LostItem | None,
        error: Exception,
    ) -> Any:
        """A dead actor: replace it, queue its waiting calls again, and answer its running item (the
        first of its calls: an actor runs them in order)."""
        todo.extendleft(index for index, _ in reversed(queued.pop(actor)))
        replacement = self._new_actor()
        self._actors[self._actors.index(actor)] = replacement
        queued[replacement] = deque()
        if on_lost is None:
            raise WorkerError(f"a Ray rollout actor died (killed, out of memory): {error}") from error
        return on_lost(item, "its Ray rollout actor died running it (killed, out of memory)")

    def _replace_actors(self) -> None:
        """Fresh actors in place of those still busy with the calls of a failed `map`."""
        self.close()
        self._actors = [self._new_actor() for _ in range(self.workers)]

    def run(
        self, policy: Policy, cases: Sequence[Case], progress: str | None = None
    ) -> list[Trajectory]:
        """Run `policy` on every case; the trajectories come back in the order of `cases`."""
        return self.map(partial(run_episode, policy=policy), cases, progress)

    def close(self) -> None:
        """Close the actors' envs and end the actors; Ray itself stays up for the command's next
        pool, and shuts down when the command exits."""
        import ray

        with contextlib.suppress(ray.exceptions.RayError):  # a dead or stuck actor: killed below
            ray.get([actor.close.remote() for actor in self._actors], timeout=30)
        for actor in self._actors:
            ray.kill(actor)
        self._actors = []

    def __enter__(self) -> RayPool:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
