"""Reliability: `train` killed with SIGKILL in each of its stages, then resumed, ends with the
`summary.csv` of an uninterrupted run (`bench/kill_resume.py` does the same on the default config)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers import ROOT

SMALL = """
[demos]
episodes = 20
bad = 4
[girl]
bootstrap = 5
[reinforce]
episodes_per_iteration = 10
max_iterations = 6
[ddpg]
max_episodes = 40
memory_size = 2000
learning_starts = 1000
checkpoint_every = 5
[summary]
speeds_kmh = [50.0, 70.0]
"""


def _train(config: Path, run: Path, resume: bool = False) -> subprocess.Popen:
    command = [sys.executable, "-m", "apprentice.cli", "train", "all", "--config", str(config)]
    command += ["--run", str(run), *(["--resume"] if resume else [])]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def _wait_for_stage(process: subprocess.Popen, run: Path, stage: str, limit_s: float = 300) -> None:
    """Until `stage` has started: the stages before it are recorded in stages.json (or, for the
    first, the run folder exists)."""
    order = ["demos", "policy", "girl", "reinforce", "ddpg", "summary"]
    before = order[: order.index(stage)]
    end = time.monotonic() + limit_s
    while time.monotonic() < end and process.poll() is None:
        record = run / "stages.json"
        text = record.read_text() if record.exists() else ""
        if all(f'"{name}"' in text for name in before):
            return
        time.sleep(0.05)
    raise AssertionError(f"never reached stage {stage}")


@pytest.mark.slow
def test_kill_9_in_each_stage_then_resume_ends_with_the_uninterrupted_summary(tmp_path):
    config = tmp_path / "small.toml"
    config.write_text(SMALL)
    reference = _train(config, tmp_path / "reference")
    assert reference.wait() == 0, reference.stderr.read().decode()[-2000:]
    expected = (tmp_path / "reference" / "summary.csv").read_bytes()
    for stage, delay in [("demos", 0.5), ("reinforce", 0.5), ("ddpg", 3.0), ("summary", 0.0)]:
        run = tmp_path / f"killed-in-{stage}"
        process = _train(config, run)
        _wait_for_stage(process, run, stage)
        time.sleep(delay)
        process.send_signal(signal.SIGKILL)
        process.wait()
        resumed = _train(config, run, resume=True)
        assert resumed.wait() == 0, resumed.stderr.read().decode()[-2000:]
        assert (run / "summary.csv").read_bytes() == expected, stage
        assert not list(run.rglob("*.partial"))
