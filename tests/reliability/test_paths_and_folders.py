"""Reliability: names from inputs never leave their folder, and a folder of results is replaced as a
whole or not at all, and never one the command did not make."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from apprentice.evaluation.batch import load_batch
from sumo_net.errors import InputError
from sumo_net.files import remove_partials, write_folder
from tests.helpers import ROOT

ESCAPING_IDS = ["x/../../../escaped", "../up", ".hidden", "a b", "-flag", ""]


@pytest.mark.parametrize("case_id", ESCAPING_IDS)
def test_case_ids_that_would_leave_their_folder_are_refused(case_id, tmp_path):
    batch = tmp_path / "batch.toml"
    batch.write_text(f'[[case]]\nid = "{case_id}"\nspeed_kmh = 50\napproach_m = 300\n')
    with pytest.raises(InputError, match="case id") as error:
        load_batch(batch)
    assert str(batch) in str(error.value) and "\n" not in str(error.value)


def _old_folder(tmp_path: Path) -> Path:
    out = tmp_path / "report"
    out.mkdir()
    (out / ".made").touch()
    (out / "report.md").write_text("old\n")
    return out


def test_a_failed_write_leaves_the_old_folder_and_no_staging(tmp_path):
    out = _old_folder(tmp_path)

    def write(folder: Path) -> None:
        (folder / "report.md").write_text("new, half\n")
        raise RuntimeError("killed halfway")

    with pytest.raises(RuntimeError):
        write_folder(out, write, ".made")
    assert (out / "report.md").read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_a_folder_the_command_did_not_make_is_never_replaced(tmp_path):
    notes = tmp_path / "notes"
    notes.mkdir()
    (notes / "mine.txt").write_text("keep me\n")
    with pytest.raises(InputError, match="not made by this command"):
        write_folder(notes, lambda folder: None, ".made")
    assert (notes / "mine.txt").read_text() == "keep me\n"


SLOW_WRITER = """
import sys, time
from pathlib import Path
from sumo_net.files import write_folder
def write(folder):
    Path(sys.argv[2]).touch()
    for i in range(50):
        (folder / f"figure{i}.png").write_text("new")
        time.sleep(0.02)
    (folder / "report.md").write_text("new\\n")
write_folder(Path(sys.argv[1]), write, ".made")
"""


@pytest.mark.parametrize("delay", [0.0, 0.3, 0.6])
def test_kill_9_while_writing_a_folder_leaves_the_old_one_whole(delay, tmp_path):
    out = _old_folder(tmp_path)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    started = tmp_path / "started"
    writer = subprocess.Popen([sys.executable, "-c", SLOW_WRITER, str(out), str(started)], env=env)
    while not started.exists():
        assert writer.poll() is None, "the writer died before writing"
        time.sleep(0.01)
    time.sleep(delay)  # the write takes ≥ 1 s: killed in its middle
    os.kill(writer.pid, signal.SIGKILL)
    writer.wait()
    assert sorted(p.name for p in out.iterdir()) == [".made", "report.md"]
    assert (out / "report.md").read_text() == "old\n"
    assert any(p.name.endswith(".partial") for p in tmp_path.iterdir())  # the killed staging
    remove_partials(tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report", "started"]
