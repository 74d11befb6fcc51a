"""Reliability: demonstration sets that cannot be used are refused in one line, before anything is
fitted or written: an empty request, a header-only CSV, a binary sidecar, a road changed or gone since
the set was recorded."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from irl.demos.dataset import sidecar_path
from sumo_net import DEFAULT_SCENARIO
from tests.helpers import apprentice_here
from tests.reliability.helpers import apprentice, assert_bad_input, snapshot


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[Path, Path]:
    """3 demonstrations recorded on a private copy of the shipped road: (folder, demos.csv)."""
    folder = tmp_path_factory.mktemp("recorded")
    road = folder / "road"
    shutil.copytree(DEFAULT_SCENARIO, road)
    demos = folder / "demos.csv"
    args = ["--episodes", 3, "--bad", 0, "--workers", 0, "--scenario", road, "--out", demos]
    result = apprentice_here("demos", "generate", *args)
    assert result.returncode == 0, result.stderr
    return folder, demos


def _header_only(demos: Path) -> None:
    demos.write_text(demos.read_text().splitlines()[0] + "\n")


def _binary_sidecar(demos: Path) -> None:
    sidecar_path(demos).write_bytes(bytes(range(256)))


def _road_changed(demos: Path) -> None:
    routes = Path(json.loads(sidecar_path(demos).read_text())["scenario"]) / "road.rou.xml"
    routes.write_text(routes.read_text().replace("</routes>", "<!-- edited --></routes>"))


def _road_gone(demos: Path) -> None:
    meta = json.loads(sidecar_path(demos).read_text())
    sidecar_path(demos).write_text(json.dumps({**meta, "scenario": str(demos.parent / "nowhere")}))


BROKEN_SETS = {
    "header only": (_header_only, "no episodes"),
    "binary sidecar": (_binary_sidecar, "malformed JSON"),
    "road changed since recording": (_road_changed, "changed since the set was recorded"),
    "road gone": (_road_gone, "cannot be loaded"),
}


@pytest.mark.parametrize("kind", BROKEN_SETS)
@pytest.mark.parametrize("command", ["policy", "fit"])
def test_unusable_demonstration_sets_are_refused_in_one_line(recorded, tmp_path, kind, command):
    source, _ = recorded
    folder = tmp_path / "copy"
    shutil.copytree(source, folder)
    demos = folder / "demos.csv"
    meta = json.loads(sidecar_path(demos).read_text())
    sidecar_path(demos).write_text(json.dumps({**meta, "scenario": str(folder / "road")}))
    change, problem = BROKEN_SETS[kind]
    change(demos)
    before = snapshot(tmp_path)
    out = tmp_path / "out.npz"
    result = apprentice_here("irl", command, "--demos", demos, "--out", out, "--workers", 0)
    assert_bad_input(result, problem)
    assert snapshot(tmp_path) == before


def test_generating_no_episodes_is_refused_and_writes_nothing(tmp_path):
    result = apprentice("demos", "generate", "--episodes", 0, "--bad", 0, "--out", tmp_path / "d.csv")
    assert_bad_input(result, "--episodes")
    assert list(tmp_path.iterdir()) == []
