"""Rollout workers (issue 18, fault 1 and 5): a worker's exception, unpicklable or not, and a killed
worker each surface as an error in the parent, never a hang; Ctrl-C stops a running pool; the workers'
SUMO driver files do not outlive them."""

from __future__ import annotations

import importlib
import inspect
import json
import os
import pickle
import pkgutil
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sumo_net import Case, RolloutPool, ScenarioError, StopSignEnv, run_episode
from sumo_net.errors import InputError
from tests.conftest import ROOT
from tests.helpers import apprentice_here
from tests.reliability.helpers import apprentice, assert_bad_input, run_guarded

PACKAGES = ("sumo_net", "irl", "agent", "apprentice")


class TwoArgumentError(Exception):
    """Like ScenarioError before issue 18: its constructor's arguments are not its `args`, so it
    pickles but cannot be unpickled."""

    def __init__(self, path: str, problem: str) -> None:
        super().__init__(f"{path}: {problem}")


def coast(obs, rng) -> float:
    return 0.0


def episode_or_fault(env: StopSignEnv, item: tuple[str, Case]) -> int:
    """A real episode, except that case seed 2 fails in the way `kind` names."""
    kind, case = item
    if case.seed == 2:
        if kind == "input error":
            raise InputError("case 2: a bad value")
        if kind == "unpicklable error":
            raise TwoArgumentError("case 2", "cannot travel as itself")
        if kind == "killed worker":
            os.kill(os.getpid(), signal.SIGKILL)
    return len(run_episode(env, case, coast))


def faulty_pool(kind: str) -> None:
    """Print, as JSON, what `RolloutPool.map` raised for a batch with one faulty case (seed 2)."""
    items = [(kind, Case(initial_speed=10.0, seed=seed)) for seed in range(6)]
    try:
        with RolloutPool(workers=2) as pool:
            pool.map(episode_or_fault, items)
    except Exception as error:
        report = {"type": type(error).__name__, "message": str(error)}
        print(json.dumps(report | {"notes": getattr(error, "__notes__", [])}))


def _project_exception_classes() -> set[type]:
    """Every exception class defined in the project's packages (every module imported but the
    `__main__` ones, which run the CLI)."""
    classes = set()
    for package in PACKAGES:
        found = pkgutil.walk_packages([str(ROOT / package)], prefix=f"{package}.")
        names = [package] + [info.name for info in found if not info.name.endswith("__main__")]
        for name in names:
            module = importlib.import_module(name)
            for _, value in inspect.getmembers(module, inspect.isclass):
                if issubclass(value, BaseException) and value.__module__ == name:
                    classes.add(value)
    return classes


def _examples() -> list[BaseException]:
    from apprentice.cli.main import Terminated
    from irl.demos.dataset import DemoError
    from sumo_net.backend import DisplayError
    from sumo_net.env_inputs import EnvClosedError, ResetNeededError
    from sumo_net.rollout import WorkerError

    return [
        InputError("x.toml: a bad value"),
        ScenarioError("road.net.xml", "a bad lane"),
        DemoError("d.csv: line 3, column v: 'x' is not a finite value"),
        WorkerError("TypeError: something"),
        DisplayError("render_mode 'human' needs a display"),
        EnvClosedError("step() on a closed env"),
        ResetNeededError("step() before reset()"),
        Terminated(),
    ]


@pytest.mark.parametrize("example", _examples(), ids=lambda e: type(e).__name__)
def test_project_exceptions_survive_pickling(example):
    """A worker sends its exception to the parent by pickle: every project exception comes back
    equal in type, message and attributes."""
    example.add_note("a note")
    copy = pickle.loads(pickle.dumps(example))
    assert type(copy) is type(example)
    assert str(copy) == str(example) and copy.args == example.args
    assert vars(copy) == vars(example)


def test_every_project_exception_has_a_pickling_example():
    assert _project_exception_classes() <= {type(e) for e in _examples()}


@pytest.fixture(scope="module")
def demos_with_missing_scenario(tmp_path_factory) -> Path:
    """4 demonstrations whose sidecar names a scenario folder that does not exist (generated in this
    process: only the command that reads them is the test's)."""
    folder = tmp_path_factory.mktemp("demos")
    demos = folder / "d.csv"
    args = ["--episodes", 4, "--bad", 0, "--workers", 0, "--out", demos]
    result = apprentice_here("demos", "generate", *args)
    assert result.returncode == 0, result.stderr
    sidecar = demos.with_suffix(".json")
    meta = json.loads(sidecar.read_text())
    sidecar.write_text(json.dumps(meta | {"scenario": str(folder / "nowhere")}))
    return demos


FAULTS = {
    "input error": ("InputError", "case 2: a bad value"),
    "unpicklable error": ("WorkerError", "TwoArgumentError: case 2: cannot travel as itself"),
    "killed worker": ("WorkerError", "died"),
}


@pytest.fixture(scope="module")
def pool_faults() -> dict[str, dict]:
    """What `RolloutPool.map` raised for each kind of fault in `FAULTS`, one pool after another in
    one guarded process (a hang fails them, its process group killed; one start of the project's
    imports rather than three)."""
    code = "from tests.reliability.test_workers import FAULTS, faulty_pool\n"
    code += "for kind in FAULTS:\n    faulty_pool(kind)"
    result = run_guarded(["-c", code], cwd=ROOT)
    assert result.returncode == 0, result.stderr
    return dict(zip(FAULTS, map(json.loads, result.stdout.splitlines()), strict=True))


@pytest.mark.parametrize("kind", [*FAULTS, "scenario error at the CLI"])
def test_worker_exceptions_surface_never_hang(kind, request):
    if kind == "scenario error at the CLI":  # the reproduction: it used to hang forever
        demos = request.getfixturevalue("demos_with_missing_scenario")
        out = demos.parent / "p.npz"
        result = apprentice("irl", "policy", "--demos", demos, "--out", out)
        assert_bad_input(result, "nowhere", "no such file or folder")
        assert not out.exists()
        return
    report = request.getfixturevalue("pool_faults")[kind]
    error_type, message = FAULTS[kind]
    assert report["type"] == error_type and message in report["message"], report
    if kind != "killed worker":
        assert any("rollout item 2" in note for note in report["notes"]), report


def _sigint_as_in_a_terminal() -> None:
    """SIGINT's default action in the child, whatever the suite inherited: a shell starts background
    jobs (`make test &`) with SIGINT ignored, and an ignored signal stays ignored across exec."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("done", [0, 4], ids=["while the workers start", "mid-pool"])
def test_ctrl_c_stops_a_running_pool(tmp_path, done):
    """Ctrl-C (SIGINT to the terminal's process group) once `done` episodes are done stops the
    command within seconds, in one line. 4000 episodes last longer than one interval of the plain
    progress lines (`sumo_net.progress.LOG_INTERVAL`), so a line shows episodes done before the end."""
    out = tmp_path / "d.csv"
    log = tmp_path / "stderr.txt"
    args = ["-m", "apprentice.cli", "demos", "generate", "--episodes", "4000", "--out", str(out)]
    with log.open("w") as stderr:
        process = subprocess.Popen(
            [sys.executable, *args], stderr=stderr, stdout=subprocess.DEVNULL, start_new_session=True,
            env=dict(os.environ, PYTHONPATH=str(ROOT)), preexec_fn=_sigint_as_in_a_terminal,
        )  # fmt: skip
    try:
        deadline = time.monotonic() + 60.0
        while max(map(int, re.findall(r"(\d+)/4000", log.read_text())), default=-1) < done:
            assert process.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.2)
        os.killpg(process.pid, signal.SIGINT)
        code = process.wait(timeout=30.0)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    text = log.read_text()
    assert code == 130, text
    assert "apprentice: interrupted" in text and "Traceback" not in text
    assert not out.exists()


def _driver_folders(folder: Path) -> list[Path]:
    return sorted(folder.glob("sumo-driver-*"))


DRIVER = {"carFollowModel": "IDM", "accel": 1.8, "decel": 2.5}

NEVER_CLOSED = (
    "from sumo_net import StopSignEnv; env = StopSignEnv(); "
    f"env.reset(seed=0, options={{'driver': {DRIVER!r}}}); import tempfile, glob; "
    "assert glob.glob(tempfile.gettempdir() + '/sumo-driver-*')"
)


@pytest.mark.parametrize("how", ["env closed", "env never closed", "pool workers"])
def test_workers_leave_no_temp_folders(how, tmp_path, monkeypatch):
    """The SUMO driver file's temporary folder goes when the env closes, or at interpreter exit."""
    temp = tmp_path / "tmp"
    temp.mkdir()
    if how == "env closed":
        import tempfile

        monkeypatch.setattr(tempfile, "tempdir", str(temp))
        env = StopSignEnv()
        try:
            env.reset(seed=0, options={"driver": DRIVER})
            assert _driver_folders(temp)
        finally:
            env.close()
    elif how == "env never closed":
        result = run_guarded(["-c", NEVER_CLOSED], cwd=ROOT, TMPDIR=str(temp))
        assert result.returncode == 0, result.stderr
    else:
        demos = tmp_path / "d.csv"
        result = apprentice(
            "demos", "generate", "--episodes", 4, "--bad", 0, "--out", demos, TMPDIR=str(temp)
        )
        assert result.returncode == 0, result.stderr
    assert _driver_folders(temp) == []


KILLED_PARENT = (
    "import os, signal; from sumo_net import Case, Dynamics, RolloutPool; "
    "from tests.helpers import StopController; pool = RolloutPool(2); "
    "pool.run(StopController(Dynamics()), [Case(10.0, seed=i) for i in range(4)]); "
    "print(' '.join(map(str, pool._executor._processes)), flush=True); "
    "os.kill(os.getpid(), signal.SIGKILL)"
)


def test_workers_exit_when_their_parent_is_killed():
    """A parent killed outright (SIGKILL: no cleanup runs) leaves no worker behind holding a SUMO."""
    result = run_guarded(["-c", KILLED_PARENT], cwd=ROOT)
    assert result.returncode == -signal.SIGKILL, result.stderr
    workers = [int(pid) for pid in result.stdout.split()]
    assert len(workers) == 2
    deadline = time.monotonic() + 10.0
    while any(_alive(pid) for pid in workers):
        assert time.monotonic() < deadline, f"workers {workers} outlived their parent"
        time.sleep(0.2)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True
