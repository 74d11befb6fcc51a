"""Scenario folders (issue 18, faults 2 and 4): hand-edited nets and bad build flags give one line
naming the file and the problem; `scenario build --force` deletes only a folder that build made.
The commands run in this process (`tests.helpers.apprentice_here`; `tests/sumo_net/test_scenario.py`
starts one as a user does)."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from sumo_net import DEFAULT_SCENARIO, Scenario, ScenarioError
from sumo_net.build import BUILD_MARKER
from tests.helpers import apprentice_here as apprentice
from tests.reliability.helpers import assert_bad_input, snapshot

APPROACH_LANE = r'(<lane id="start_to_stop_0" index="0" speed=")16\.6667(" length=")400\.0000"'
"""The default road's approach lane in its net: speed 60 km/h (m/s), length 400 m."""


def _speed(value: str) -> tuple[str, str]:
    return APPROACH_LANE, rf'\g<1>{value}\g<2>400.0000"'


def _length(value: str) -> tuple[str, str]:
    return APPROACH_LANE, rf'\g<1>16.6667\g<2>{value}"'


HAND_EDITS = {  # (regex, replacement) in road.net.xml, and the problem the error names
    "renamed edge": ((re.escape('"stop_to_end'), '"stop_to_exit'), "route uses edge 'stop_to_end'"),
    "renamed edge definition": (
        (re.escape('<edge id="stop_to_end"'), '<edge id="stop_to_exit"'),
        "uses edge 'stop_to_end', not in this net",
    ),
    "non-numeric lane speed": (_speed("fast"), "speed='fast' is not a number"),
    "NaN lane speed": (_speed("nan"), "speed='nan' must be positive"),
    "zero lane speed": (_speed("0"), "speed='0' must be positive"),
    "negative lane speed": (_speed("-5"), "speed='-5' must be positive"),
    "zero lane length": (_length("0"), "length='0' must be positive"),
    "negative lane length": (_length("-400"), "length='-400' must be positive"),
    "non-numeric lane length": (_length("long"), "length='long' is not a number"),
}


@pytest.mark.parametrize("edit", HAND_EDITS)
def test_hand_edited_nets_name_the_problem(tmp_path, edit):
    folder = tmp_path / "road"
    shutil.copytree(DEFAULT_SCENARIO, folder)
    (pattern, replacement), problem = HAND_EDITS[edit]
    net = folder / "road.net.xml"
    text = net.read_text()
    edited = re.sub(pattern, replacement, text)
    assert edited != text
    net.write_text(edited)
    with pytest.raises(ScenarioError, match=re.escape(problem)):
        Scenario.load(folder)
    before = snapshot(folder)
    assert_bad_input(apprentice("scenario", "check", folder), "road.net.xml", problem)
    assert snapshot(folder) == before


BAD_LAYOUTS = {
    "approach inf": (["--approach", "inf"], "--approach: must be in (0, 10000] m, got inf"),
    "approach NaN": (["--approach", "nan"], "--approach: must be in (0, 10000] m, got nan"),
    "approach 0": (["--approach", "0"], "--approach: must be in (0, 10000] m, got 0"),
    "after negative": (["--after", "-5"], "--after: must be in (0, 10000] m, got -5"),
    "cross limit inf": (["--cross-limit", "inf"], "--cross-limit: must be in [5, 200] km/h, got inf"),
    "limit position NaN": (["--limit", "0:60", "--limit", "nan:40"], "--limit positions"),
}


@pytest.mark.parametrize("layout", BAD_LAYOUTS)
def test_bad_build_lengths_are_refused(tmp_path, layout):
    flags, problem = BAD_LAYOUTS[layout]
    result = apprentice("scenario", "build", tmp_path / "road", *flags)
    assert_bad_input(result, problem)
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """A folder `scenario build` made (with its marker)."""
    folder = tmp_path_factory.mktemp("built") / "road"
    assert apprentice("scenario", "build", folder).returncode == 0
    assert (folder / BUILD_MARKER).is_file()
    return folder


def _notes(root: Path) -> tuple[Path, Path]:
    (root / "notes").mkdir()
    (root / "notes" / "ideas.txt").write_text("not a scenario\n")
    return root / "notes", root


def _file(root: Path) -> tuple[Path, Path]:
    (root / "road").write_text("a file\n")
    return root / "road", root


def _current_folder(root: Path) -> tuple[Path, Path]:
    (root / "keep.txt").write_text("mine\n")
    return Path("."), root


def _copy_of_built(built: Path):
    def make(root: Path) -> tuple[Path, Path]:
        shutil.copytree(built, root / "road")
        return Path("."), root / "road"

    return make


@pytest.mark.parametrize(
    "case", ["a folder of notes", "the current folder", "a file", "a built folder holding the cwd"]
)
def test_force_replaces_only_built_folders(tmp_path, built, case):
    """OUT given with --force, and the folder the command runs in: nothing may be deleted."""
    make = {
        "a folder of notes": _notes,
        "the current folder": _current_folder,
        "a file": _file,
        "a built folder holding the cwd": _copy_of_built(built),
    }[case]
    out, cwd = make(tmp_path)
    before = snapshot(tmp_path)
    result = apprentice("scenario", "build", out, "--force", cwd=cwd)
    assert_bad_input(result, str(out))
    assert snapshot(tmp_path) == before


def test_force_rebuilds_a_built_folder(tmp_path, built):
    folder = tmp_path / "road"
    shutil.copytree(built, folder)
    (folder / "road.rou.xml").write_text("edited by hand\n")
    result = apprentice("scenario", "build", folder, "--force", "--approach", "300")
    assert result.returncode == 0, result.stderr
    assert Scenario.load(folder).stop.position == pytest.approx(300.0, abs=0.01)
    assert (folder / BUILD_MARKER).is_file()
