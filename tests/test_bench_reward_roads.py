"""bench/reward_roads.py's report: a rerun on one run folder rewrites that run's section only, and runs
at the same time keep each other's sections (`bench/shared_files.py`)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from bench.reward_roads import HEADER, marks, merge_section
from bench.shared_files import replace_text, shared_file
from tests.helpers import ROOT


def test_a_rerun_replaces_only_its_own_section():
    report = "\n".join(HEADER)
    report = merge_section(report, Path("runs/a"), ["## runs/a", "first"])
    report = merge_section(report, Path("runs/b"), ["## runs/b", "kept"])
    report += "\nprose written by hand\n"
    rerun = merge_section(report, Path("runs/a"), ["## runs/a", "second"])
    assert "second" in rerun and "first" not in rerun
    assert "kept" in rerun and "prose written by hand" in rerun
    assert rerun.index("second") < rerun.index("kept")  # in place, not appended
    start, end = marks(Path("runs/a"))
    assert rerun.count(start) == 1 and rerun.count(end) == 1
    assert rerun.startswith("\n".join(HEADER))


RECORD = (
    "import sys; from pathlib import Path; from bench.reward_roads import record\n"
    "out, folder = Path(sys.argv[1]), Path(sys.argv[2])\n"
    "record(out / 'r.md', out / 'r.json', folder, [f'## {folder}'], {'i': 0})\n"
)
"""A bench run's write, as `main` makes it after a folder's evaluation."""


def _record(out: Path, folder: str) -> subprocess.Popen:
    environment = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-c", RECORD, str(out), folder], env=environment, text=True,
        stderr=subprocess.PIPE,
    )  # fmt: skip


def _sections(out: Path) -> tuple[set[str], set[str]]:
    """The folders that have a section in the report and those that have an entry in the JSON."""
    report = (out / "r.md").read_text()
    return set(re.findall(r"<!-- reward_roads.py: (\S+) -->", report)), set(
        json.loads((out / "r.json").read_text())
    )


def _add_a0(name: str, text: str | None) -> str:
    """`text` of r.md or r.json with runs/a0's section or entry added, as another run writes it."""
    if name == "r.json":
        return json.dumps({**json.loads(text or "{}"), "runs/a0": {"i": 0}})
    return merge_section(text or "\n".join(HEADER), Path("runs/a0"), ["## runs/a0"])


@pytest.mark.parametrize("name", ["r.md", "r.json"])
def test_a_run_writing_while_another_holds_the_file_waits_and_both_parts_land(tmp_path, name):
    with shared_file(tmp_path / name) as text:
        writer = _record(tmp_path, "runs/b0")
        first = writer.stderr.readline()  # the wait's message, or "" when it wrote without waiting
        assert first.startswith("waiting for"), (first, writer.wait(60), writer.stderr.read())
        replace_text(tmp_path / name, _add_a0(name, text))
    assert writer.wait(60) == 0, writer.stderr.read()
    sections, entries = _sections(tmp_path)
    assert (sections if name == "r.md" else entries) == {"runs/a0", "runs/b0"}
