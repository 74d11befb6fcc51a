"""The operating system's errors on files (issue 25): a full disk (ENOSPC), a read-only file system
(EROFS), a path too long (ENAMETOOLONG), a symbolic link loop (ELOOP), a folder nobody may write in
(EACCES) are one line naming the path, exit code 74, no traceback, and nothing is marked done.

Every fault is real: a full disk and a read-only one are small tmpfs mounts in a mount namespace of the
command's own (`unshare`; the tests skip where it is not allowed); a forbidden folder is a chmod'ed
one, or for root, whom chmod does not stop, sysfs (/sys/kernel), where no one may create a file."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from apprentice.cli.main import main
from apprentice.cli.os_errors import EXIT_OS_ERROR
from apprentice.report.build import REPORT_MARKER
from sumo_net.build import BUILD_MARKER
from sumo_net.family_folder import FAMILY_MARKER
from sumo_net.files import PARTIAL_SUFFIX
from tests.conftest import ROOT
from tests.helpers import SMALL_FAMILY, apprentice_here
from tests.reliability.helpers import HANG_LIMIT_S
from tests.reliability.test_kill_resume import SMALL

MOUNT = {"ENOSPC": "size=16k", "EROFS": "ro"}
"""The tmpfs mount options of each fault that needs a mount."""


def _unshare_allowed() -> bool:
    try:
        return subprocess.run(["unshare", "-rm", "true"], capture_output=True).returncode == 0
    except OSError:
        return False


def apprentice_on_mount(
    fault: str, folder: Path, *args: object
) -> tuple[subprocess.CompletedProcess, list[str]]:
    """`apprentice args…` with a tmpfs (`MOUNT[fault]`) on `folder`, seen by this command alone; also
    the files it left there (relative paths), listed before the mount goes with the namespace."""
    if not _unshare_allowed():
        pytest.skip("no mount namespace here (unshare -rm) for a small or read-only tmpfs")
    folder.mkdir(parents=True, exist_ok=True)
    logs = folder.parent / f"{folder.name}-logs"
    logs.mkdir()
    command = shlex.join([sys.executable, "-m", "apprentice.cli", *map(str, args)])
    listing = shlex.join([sys.executable, "-c", LIST_FILES, str(folder)])
    script = (
        f"{shlex.join(['mount', '-t', 'tmpfs', '-o', MOUNT[fault], 'tmpfs', str(folder)])} && "
        f"{{ {command} >{logs}/stdout 2>{logs}/stderr; echo $? >{logs}/code; {listing}; }}"
    )
    listed = subprocess.run(
        ["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT)), timeout=HANG_LIMIT_S,
    )  # fmt: skip
    assert listed.returncode == 0, listed.stderr
    code = int((logs / "code").read_text())
    stdout, stderr = (logs / "stdout").read_text(), (logs / "stderr").read_text()
    return subprocess.CompletedProcess(args, code, stdout, stderr), json.loads(listed.stdout)


LIST_FILES = """
import json, pathlib, sys
folder = pathlib.Path(sys.argv[1])
print(json.dumps(sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())))
"""
DONE_MARKERS = {
    "stages.json", "evaluation.json", "d.json", FAMILY_MARKER, BUILD_MARKER, REPORT_MARKER,
}  # fmt: skip
"""The files that say a command's work is done (the demonstration set's: its sidecar, written after
its CSV); with a disk too small for the first data, none of them may be there."""


def forbidden_folder(tmp_path: Path) -> Path:
    """A folder in which this process may not create a file (EACCES)."""
    if os.geteuid() == 0:
        if not Path("/sys/kernel").is_dir():
            pytest.skip("root, and no sysfs: no folder root may not write in")
        return Path("/sys/kernel")
    folder = tmp_path / "forbidden"
    folder.mkdir()
    folder.chmod(0o555)
    return folder


def faulty_path(fault: str, tmp_path: Path) -> Path:
    """A folder where writing fails with `fault` (for the mounted ones: the mount point)."""
    if fault == "ENAMETOOLONG":
        return tmp_path / ("n" * 300)
    if fault == "ELOOP":
        (tmp_path / "loop").symlink_to("loop")
        return tmp_path / "loop"
    if fault == "EACCES":
        return forbidden_folder(tmp_path)
    return tmp_path / "mount"


def assert_os_error(result: subprocess.CompletedProcess, fault: str, path: Path) -> str:
    """Exit code 74, no traceback, one error line (after any progress lines) naming `path` (or a
    path in it, by the name asked for, never a temporary one) and `fault`; returns the line."""
    errors = [line for line in result.stderr.splitlines() if line.startswith("apprentice:")]
    assert result.returncode == EXIT_OS_ERROR, (result.returncode, result.stderr)
    assert "Traceback" not in result.stderr and len(errors) == 1, result.stderr
    faults = ("EACCES", "EPERM") if fault == "EACCES" else (fault,)
    assert str(path) in errors[0] and any(f"({name})" in errors[0] for name in faults), errors[0]
    assert "/." not in errors[0], errors[0]  # a temporary name stands as its final one
    return errors[0]


@pytest.fixture(scope="module")
def evaluated(run, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("evaluation")
    args = ["evaluate", "--run", run, "--policies", "sumo", "--out", out, "--workers", 0]
    assert main(list(map(str, args))) == 0
    return out


def _command(name: str, out: Path, tmp_path: Path, request: pytest.FixtureRequest) -> list[object]:
    """The command line of `name` writing to `out`."""
    if name == "train all":
        config = tmp_path / "small.toml"
        config.write_text("[run]\nworkers = 0\n" + SMALL)
        return ["train", "all", "--config", config, "--run", out]
    if name == "demos generate":
        return ["demos", "generate", "--episodes", 4, "--bad", 0, "--workers", 0, "--out", out / "d.csv"]
    if name == "evaluate":
        run_folder = request.getfixturevalue("run")
        return ["evaluate", "--run", run_folder, "--policies", "sumo", "--workers", 0, "--out", out]
    if name == "report":
        run_folder, evaluation = request.getfixturevalue("run"), request.getfixturevalue("evaluated")
        return ["report", "--run", run_folder, "--evaluation", evaluation, "--out", out]
    if name == "scenario build":
        return ["scenario", "build", out, "--approach", 200]
    if name == "scenario sample":
        family = tmp_path / "family.toml"
        family.write_text(SMALL_FAMILY)
        return ["scenario", "sample", family, "--n", 2, "--out", out, "--cache", tmp_path / "cache"]
    sweep = tmp_path / "sweep.toml"  # sweep
    sweep.write_text('[sweep]\nname = "s"\nbase = "small.toml"\n[grid]\n"demos.seed" = [0]\n')
    (tmp_path / "small.toml").write_text(SMALL)
    return ["sweep", sweep, "--out", out]


CASES = [
    ("train all", "ENOSPC"),
    ("demos generate", "ENOSPC"),
    ("scenario sample", "ENOSPC"),
    ("sweep", "EROFS"),
    ("evaluate", "EROFS"),
    ("report", "ENAMETOOLONG"),
    ("scenario build", "ENAMETOOLONG"),
    ("evaluate", "ELOOP"),
    ("demos generate", "ELOOP"),
    ("scenario build", "EACCES"),
    ("demos generate", "EACCES"),
]
"""(command, fault): each command once at least, each fault on two (the demonstrations of `demos
generate` written straight into a forbidden folder: EACCES, not EPERM as for a new folder there)."""


SLOW_CASES = {("sweep", "EROFS"), ("evaluate", "EROFS"), ("report", "ENAMETOOLONG")}
"""The cases of over 3 s each, run by `make test-all`: their faults stay in the normal suite on another
command."""


@pytest.mark.parametrize(
    ("name", "fault"),
    [pytest.param(*c, marks=pytest.mark.slow) if c in SLOW_CASES else c for c in CASES],
    ids=[f"{n}: {f}" for n, f in CASES],
)
def test_an_os_error_is_one_line_and_nothing_is_marked_done(name, fault, tmp_path, request):
    folder = faulty_path(fault, tmp_path)
    into = folder if (name, fault) == ("demos generate", "EACCES") else folder / "out"
    args = _command(name, into, tmp_path, request)
    if fault in MOUNT:
        result, left = apprentice_on_mount(fault, folder, *args)
        assert not [f for f in left if f.endswith(PARTIAL_SUFFIX) or Path(f).name in DONE_MARKERS]
    else:  # no mount namespace needed: the command runs in this process
        result = apprentice_here(*args, cwd=tmp_path)
    assert_os_error(result, fault, folder)
