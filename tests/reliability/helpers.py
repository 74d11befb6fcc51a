"""What the reliability tests share: a run and a wait that cannot hang, and the bad-input assertions."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from tests.conftest import ROOT

HANG_LIMIT_S = 120.0
"""A command still running after this long (s) counts as hung; its whole process group is killed."""


def run_guarded(
    args: list[str], cwd: Path | None = None, limit_s: float = HANG_LIMIT_S, **env: str
) -> subprocess.CompletedProcess:
    """Run `python args…` in its own process group with the project on the path; a hang (past
    `limit_s`, s) fails the test (after killing the group: workers included) instead of stalling the
    suite."""
    environment = dict(os.environ, PYTHONPATH=str(ROOT), **env)
    with subprocess.Popen(
        [sys.executable, *map(str, args)], cwd=cwd, env=environment, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
    ) as process:  # fmt: skip
        try:
            stdout, stderr = process.communicate(timeout=limit_s)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
            raise AssertionError(f"hung for {limit_s:.0f} s: {' '.join(map(str, args))}") from None
    return subprocess.CompletedProcess(args, process.returncode, stdout, stderr)


def apprentice(
    *args: object, cwd: Path | None = None, limit_s: float = HANG_LIMIT_S, **env: str
) -> subprocess.CompletedProcess:
    """The `apprentice` CLI, as `run_guarded` runs it."""
    return run_guarded(["-m", "apprentice.cli", *map(str, args)], cwd=cwd, limit_s=limit_s, **env)


def assert_bad_input(result: subprocess.CompletedProcess, *names: str) -> str:
    """Exit code 2, exactly one line on stderr naming each of `names`, no traceback; returns the line."""
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    assert len(lines) == 1, result.stderr
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under `folder` (relative path → bytes), to show a failed command changed nothing."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def wait_for(condition: Callable[[], bool], process: subprocess.Popen) -> None:
    """Poll `condition` until it holds; the process ending first, or a hang, fails the test."""
    deadline = time.monotonic() + HANG_LIMIT_S
    while not condition():
        assert process.poll() is None, "the process ended first"
        assert time.monotonic() < deadline, "hung"
        time.sleep(0.005)
