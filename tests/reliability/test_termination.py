"""SIGTERM (issue 25): a command stopped by SIGTERM ends its worker processes with it (each one closes
its SUMO), says so in one line and exits 143; a run stopped so resumes to the files of an uninterrupted
run. Also a parent killed while its workers still start leaves none of them behind."""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import ROOT
from tests.reliability.test_kill_resume import SMALL

GONE_WITHIN_S = 5.0
"""After the command ends, how long (s) its processes may take to be gone."""
STARTED_WITHIN_S = 60.0
"""How long (s) the workers of a parent killed outright (SIGKILL: it ends none) may take to end:
a worker still starting sees its parent gone once started (its imports done, seconds on a busy
machine)."""


def live_processes(session: int) -> list[str]:
    """The processes of `session` (a session id: the pid of a command started in a new session) that
    are not yet dead, as `pid command` lines; read from /proc (zombies count as dead: they hold
    nothing, and here no one may be left to reap them)."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            stat = (entry / "stat").read_text()
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, ValueError):  # not a process, or it ended meanwhile
            continue
        state, _ppid, _group, sid = stat[stat.rindex(")") + 2 :].split()[:4]
        if int(sid) == session and state not in ("Z", "X"):
            found.append(f"{entry.name} {command[:120]}")
    return found


def assert_none_left(session: int, within_s: float = GONE_WITHIN_S) -> None:
    """Every process of `session` is gone within `within_s` (s)."""
    deadline = time.monotonic() + within_s
    while live := live_processes(session):
        assert time.monotonic() < deadline, f"still alive after {within_s} s: {live}"
        time.sleep(0.1)


def start(args: list[str], log: Path, **popen: object) -> subprocess.Popen:
    """`apprentice args…` in a session of its own (its pid is the session id), its output (stdout
    and stderr) to `log`."""
    with log.open("w") as output:
        return subprocess.Popen(
            [sys.executable, "-m", "apprentice.cli", *args], stderr=output, stdout=output,
            env=dict(os.environ, PYTHONPATH=str(ROOT)), start_new_session=True, **popen,
        )  # fmt: skip


def wait_for(process: subprocess.Popen, log: Path, pattern: str, limit_s: float = 60.0) -> None:
    """Until `pattern` shows in the log (fails if the command ends, or `limit_s` passes, first)."""
    deadline = time.monotonic() + limit_s
    while not re.search(pattern, log.read_text()):
        ended = process.poll() is not None
        assert not ended or re.search(pattern, log.read_text()), log.read_text()
        assert ended or time.monotonic() < deadline, log.read_text()
        if ended:
            return
        time.sleep(0.1)


def stop(process: subprocess.Popen, how: int, group: bool = False) -> int:
    """Send `how` to the command (to its whole process group with `group`, as a terminal's job
    control or a service manager would); its exit code, its session then checked empty (within
    `GONE_WITHIN_S`, `STARTED_WITHIN_S` for SIGKILL)."""
    try:
        (os.killpg if group else os.kill)(process.pid, how)
        return process.wait(timeout=60.0)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
        assert_none_left(process.pid, STARTED_WITHIN_S if how == signal.SIGKILL else GONE_WITHIN_S)


@pytest.mark.parametrize(
    "group",
    [False, pytest.param(True, marks=pytest.mark.slow)],
    ids=["the command", "its process group"],
)
def test_sigterm_ends_the_workers_with_the_command(tmp_path, group):
    """SIGTERM mid-pool: exit 143, one line, no worker left (before: the workers outlived it, the
    multiprocessing resource tracker warned of leaked semaphores), no set written."""
    out, log = tmp_path / "d.csv", tmp_path / "stderr.txt"
    process = start(["demos", "generate", "--episodes", "4000", "--workers", "2", "--out", out], log)
    wait_for(process, log, r"[1-9]\d*/4000")
    assert stop(process, signal.SIGTERM, group) == 128 + signal.SIGTERM, log.read_text()
    text = log.read_text()
    assert "apprentice: terminated" in text and "Traceback" not in text and "leaked" not in text
    assert not out.exists()


@pytest.mark.parametrize(
    "how",
    [signal.SIGTERM, pytest.param(signal.SIGKILL, marks=pytest.mark.slow)],
    ids=["SIGTERM", "SIGKILL"],
)
def test_workers_still_starting_end_with_their_parent(tmp_path, how):
    """8 workers on 2 cores, the parent stopped while they start (import): none lives on (before:
    a worker whose parent died before its start watched pid 1 instead, and lived for ever)."""
    log = tmp_path / "stderr.txt"
    args = ["demos", "generate", "--episodes", "4000", "--workers", "8", "--out", tmp_path / "d.csv"]
    process = start(args, log)
    wait_for(process, log, r"0/4000")
    code = stop(process, how)
    assert code in (128 + signal.SIGTERM, -signal.SIGKILL), log.read_text()


def _train(config: Path, run: Path, log: Path, resume: bool) -> subprocess.Popen:
    args = ["train", "all", "--config", config, "--run", run, *(["--resume"] if resume else [])]
    return start(args, log)


CHECKPOINTS = ("reinforce/reinforce_state.npz", "ddpg/ddpg.pt")
"""Resume points, which hold the training logs (and so their durations): their results are compared."""
CLOCK_KEYS = ("seconds", "commands")
"""Columns and keys that record how long a step took or the command lines that made a file: never
a result."""


def _without_clock(value: object) -> object:
    """A JSON value with `CLOCK_KEYS` dropped at every level."""
    if isinstance(value, dict):
        return {k: _without_clock(v) for k, v in value.items() if k not in CLOCK_KEYS}
    if isinstance(value, list):
        return [_without_clock(v) for v in value]
    return value


def _results(run: Path) -> dict[str, object]:
    """The run's files, relative path → content: bytes, but CSV and JSON without `CLOCK_KEYS` and
    with the run folder's path as RUN; the lock, the checkpoints and stages.json (durations) aside."""
    results: dict[str, object] = {}
    for path in sorted(p for p in run.rglob("*") if p.is_file()):
        name = str(path.relative_to(run))
        if name in (".lock", "stages.json", *CHECKPOINTS):
            continue
        if path.suffix == ".json":
            results[name] = _without_clock(json.loads(path.read_text().replace(str(run), "RUN")))
        elif path.suffix == ".csv":
            table = pd.read_csv(path)
            results[name] = table.drop(columns=list(CLOCK_KEYS), errors="ignore").to_csv(index=False)
        else:
            results[name] = path.read_bytes()
    return results


@pytest.mark.slow
def test_sigterm_at_10_random_moments_then_resume_gives_the_uninterrupted_files(tmp_path):
    """`train all` with 2 workers stopped by SIGTERM 10 times, at seeded random moments of each
    (re)start once its stages begin (its first line), resumed each time: every stop is one line, exit
    code 143, leaves no process after 5 s (before: the parent died at once, its workers alive, and
    the multiprocessing resource tracker warned of leaked semaphores), and the last resume ends with
    the files of an uninterrupted run (`_results`: byte for byte but for durations)."""
    config = tmp_path / "small.toml"
    config.write_text("[run]\nworkers = 2\n" + SMALL)
    reference = _train(config, tmp_path / "reference", tmp_path / "reference.txt", resume=False)
    assert reference.wait() == 0, (tmp_path / "reference.txt").read_text()[-2000:]
    run, moments = tmp_path / "stopped", random.Random(25).sample(range(5, 80), 10)
    for attempt, tenths in enumerate(moments):
        log = tmp_path / f"attempt-{attempt}.txt"
        process = _train(config, run, log, resume=attempt > 0)
        wait_for(process, log, r"(?m)^\[", limit_s=120.0)
        time.sleep(tenths / 10)
        if process.poll() is not None:  # it finished before this moment
            break
        code, text = stop(process, signal.SIGTERM), log.read_text()
        if code == -signal.SIGTERM and "stage times:" in text:  # done, and leaving: SIGTERM's default
            break
        assert code == 128 + signal.SIGTERM and "apprentice: terminated" in text, (attempt, code, text)
        assert "Traceback" not in text and "leaked" not in text, text
    resumed = _train(config, run, tmp_path / "resumed.txt", resume=True)
    assert resumed.wait() == 0, (tmp_path / "resumed.txt").read_text()[-2000:]
    assert _results(run) == _results(tmp_path / "reference")
    assert not list(run.rglob("*.partial"))


class _Stopped(Exception):
    """Raised by the test's own SIGTERM handler."""


def _raise_stopped(_signum: int, _frame: object) -> None:
    raise _Stopped


def test_a_sigterm_while_the_workers_start_is_delivered_once_they_are_registered():
    """`sumo_net.rollout.sigterm_deferred`, around the pool's start: a SIGTERM inside runs no
    handler there and reaches the handler in place on leaving (before: `Terminated` raised between a
    worker's spawn and its registration left that worker alive, printing a traceback on the parent's
    semaphores; `make test-all`'s SIGTERM-at-10-moments test caught it)."""
    from sumo_net.rollout import sigterm_deferred

    previous = signal.signal(signal.SIGTERM, _raise_stopped)
    try:
        ran_through = False
        with pytest.raises(_Stopped), sigterm_deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # time for Python to run a handler, were one to run here
            ran_through = True
        assert ran_through
        assert signal.getsignal(signal.SIGTERM) is _raise_stopped
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_a_sigterm_while_the_pool_waits_for_its_workers_ends_them():
    """`RolloutPool.close` interrupted by a signal (here while a worker runs a 60 s item): the
    workers are ended before the signal's exception leaves it (before: CPython 3.11 marked the
    executor's thread stopped, nothing waited for the workers at exit, and a worker still starting
    printed a traceback on the semaphores multiprocessing had unlinked; the SIGTERM-at-10-moments
    test caught it once, a resumed REINFORCE closing its pool at once)."""
    from sumo_net.rollout import RolloutPool

    previous = signal.signal(signal.SIGTERM, _raise_stopped)
    pool = RolloutPool(2)
    try:
        assert pool._executor is not None
        workers = list(pool._executor._processes.values())
        pool._executor.submit(time.sleep, 60.0)
        threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM)).start()
        start = time.monotonic()
        with pytest.raises(_Stopped):
            pool.close()
        assert time.monotonic() - start < 30.0
        ending = time.monotonic() + 10.0  # an idle worker the executor let go may still be exiting
        while any(w.is_alive() for w in workers) and time.monotonic() < ending:
            time.sleep(0.05)
        assert [w.pid for w in workers if w.is_alive()] == []  # the 60 s item's worker too
    finally:
        pool.close(terminate=True)
        signal.signal(signal.SIGTERM, previous)
