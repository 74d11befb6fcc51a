"""The Ray backend (issue 25): an address that cannot be joined is one line, at once, and changes
nothing (a finished evaluation in `--out` stays); an actor that dies mid-batch fails only its case,
and only if it dies running it twice (it may have died of something else: the local pool's rule); a
SIGTERM or Ctrl-C while the pool waits in Ray stops it at once, as itself, and leaves no actor."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from apprentice.cli.main import main
from apprentice.evaluation.batch import load_batch
from sumo_net.ranges import KMH
from tests.apprentice.test_evaluation import KillsItsWorkerAt50
from tests.conftest import ROOT
from tests.reliability.helpers import HANG_LIMIT_S, apprentice, assert_bad_input, snapshot, wait_for
from tests.reliability.test_termination import assert_none_left

pytest.importorskip("ray")


def _gcs_running() -> bool:
    """Whether a Ray cluster runs on this machine (its GCS server): "auto" would join it."""
    for entry in Path("/proc").iterdir():
        try:
            if b"gcs_server" in (entry / "cmdline").read_bytes():
                return True
        except OSError:
            continue
    return False


@pytest.fixture(scope="module")
def evaluated(run, tmp_path_factory) -> Path:
    """A finished evaluation (`sumo` on the tiny run, the local backend): its folder."""
    out = tmp_path_factory.mktemp("evaluation")
    args = ["evaluate", "--run", run, "--policies", "sumo", "--out", out, "--workers", 1]
    assert main(list(map(str, args))) == 0
    assert (out / "evaluation.json").is_file()
    return out


@pytest.mark.parametrize(
    "address", ["auto", "127.0.0.1:1", "ray://127.0.0.1:1"], ids=["auto", "host:port", "ray://"]
)
def test_an_address_that_cannot_be_joined_is_one_line_and_changes_nothing(address, run, evaluated):
    """`auto` with no cluster here, a port where nothing listens, ray:// (without Ray's client, or
    nothing there): exit 2 in one line naming the address, within the hang limit (before: no answer
    after 150 s, or a traceback), and the finished evaluation is still there, unchanged (before: its
    evaluation.json was removed first)."""
    if address == "auto" and _gcs_running():
        pytest.skip("a Ray cluster runs on this machine: 'auto' would join it")
    before = snapshot(evaluated)
    args = ["evaluate", "--run", run, "--policies", "sumo", "--out", evaluated, "--workers", 2]
    result = apprentice(*args, "--backend", "ray", "--address", address, RAY_ADDRESS="")
    assert_bad_input(result, f"Ray address {address!r}")
    assert snapshot(evaluated) == before


class KillsItsActorOnce:
    """Coasts, but kills its own process at the start of a 50 km/h case while the file `marker`
    exists, removing it first: an actor that dies of something other than its case."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __call__(self, obs: np.ndarray, rng: np.random.Generator) -> float:
        if abs(float(obs[0]) - 50.0 * KMH) < 1e-5 and os.path.exists(self.marker):
            os.unlink(self.marker)
            os.kill(os.getpid(), signal.SIGKILL)
        return 0.0


@pytest.fixture(scope="module")
def local_ray():
    import ray

    environment = {"env_vars": {"PYTHONPATH": str(ROOT)}}  # the actors import this test module
    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning", runtime_env=environment)
    yield ray
    ray.shutdown()


@pytest.mark.slow
@pytest.mark.parametrize("dies", ["every time", "once"])
def test_an_actor_killed_mid_batch_fails_only_its_case(dies, local_ray, run, batch, tmp_path):
    """A policy that kills its Ray actor at the 50 km/h case: the evaluation ends with its tables
    and evaluation.json; killed every time, that case alone has an error (WorkerError); killed once,
    none (its case ran again on another actor)."""
    from apprentice.evaluation.resolve import PolicySpec, load_run
    from apprentice.evaluation.runner import evaluate
    from sumo_net.pools import Backend, use_backend

    marker = tmp_path / "marker"
    marker.touch()
    killer = KillsItsWorkerAt50() if dies == "every time" else KillsItsActorOnce(str(marker))
    spec = PolicySpec("killer", "killer", policy=killer)
    with use_backend(Backend("ray")):
        evaluation = evaluate(load_run(run), load_batch(batch), [spec], tmp_path / "out", workers=2)
    errors = dict(zip(evaluation.metrics["case_id"], evaluation.metrics["error"], strict=True))
    killed = errors.pop("unseen-a150-v50")
    assert set(errors.values()) == {""}
    if dies == "every time":
        assert killed.startswith("WorkerError: ") and "died" in killed
    else:
        assert killed == "" and not marker.exists()
    assert (tmp_path / "out" / "evaluation.json").is_file()


STOPPED_MID_MAP = """
import faulthandler, pathlib, signal, sys, time
import ray
from apprentice.cli.main import Terminated, _sigterm_raises
from sumo_net.ray_pool import RayPool

faulthandler.register(signal.SIGUSR1, all_threads=True)  # the test's view of a hang

def sleeps(env, item, started=pathlib.Path(sys.argv[1])):  # outlasts the test: the pool waits in Ray
    (started / str(item)).touch()
    time.sleep(600)

with _sigterm_raises():
    try:
        with RayPool(2) as pool:
            print(*ray.get([actor.ready.remote() for actor in pool._actors]), flush=True)
            pool.map(sleeps, [0, 1, 2, 3])
    except (Terminated, KeyboardInterrupt) as stop:
        print(type(stop).__name__, flush=True)
"""
"""A command's RayPool (the CLI's SIGTERM handling) in a map whose episodes outlast the test; it
prints its actors' pids, marks each episode begun in the folder it is given, then prints what stopped
it. SIGUSR1 dumps its threads' stacks to stderr."""


def communicate_or_dump(process: subprocess.Popen) -> tuple[str, str]:
    """`process`'s stdout and stderr once it exits; past `HANG_LIMIT_S` it fails the test with the
    stacks of its threads (SIGUSR1, `STOPPED_MID_MAP`), so that a hang says where it hangs."""
    try:
        return process.communicate(timeout=HANG_LIMIT_S)
    except subprocess.TimeoutExpired:
        os.kill(process.pid, signal.SIGUSR1)
        time.sleep(2.0)
        os.killpg(process.pid, signal.SIGKILL)
        pytest.fail(f"still running {HANG_LIMIT_S:g} s after the signal:\n{process.communicate()[1]}")


@pytest.mark.slow  # starts a Ray of its own (seconds)
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_a_signal_mid_map_stops_the_pool_at_once_and_leaves_no_actor(how, tmp_path):
    """SIGTERM (Ctrl-C) while the pool waits in Ray: the command sees `Terminated`
    (KeyboardInterrupt) within seconds, its actors and Ray are gone with it. Before: SIGTERM came
    back from Ray's wait only once an episode ended (here never), as a SystemError that the pool
    took for a failed item (a traceback, exit code 1, fresh actors started), and Ctrl-C waited 30 s
    for the busy actors before killing them. The signal comes once both actors run an episode, so
    the map has queued its calls and waits (a fixed sleep was short on a loaded machine)."""
    with subprocess.Popen(
        [sys.executable, "-c", STOPPED_MID_MAP, str(tmp_path)],
        env=dict(os.environ, PYTHONPATH=str(ROOT)), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, start_new_session=True,
    ) as process:  # fmt: skip
        try:
            actors = [int(pid) for pid in process.stdout.readline().split()]
            assert len(actors) == 2, process.communicate(timeout=HANG_LIMIT_S)
            wait_for(lambda: len(list(tmp_path.iterdir())) >= 2, process)
            time.sleep(0.5)  # from the calls' submission into `ray.wait`
            os.kill(process.pid, how)
            signalled = time.monotonic()
            stdout, stderr = communicate_or_dump(process)
            took_s = time.monotonic() - signalled
        finally:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
    stopped = "Terminated" if how == signal.SIGTERM else "KeyboardInterrupt"
    assert (process.returncode, stdout.split()) == (0, [stopped]), stderr
    assert "Traceback" not in stderr, stderr
    assert took_s < 15.0, took_s
    assert_none_left(process.pid)
    assert not [pid for pid in actors if Path(f"/proc/{pid}").exists()]
