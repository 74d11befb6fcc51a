"""Fixtures of the reliability tests: a copy of the small trained run of `tests/conftest.py` (`run`,
evaluated on its tiny `batch`), and `copy_run` to make a copy a test may change."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.helpers import apprentice_here

RUN_FILES = ("demos.csv", "demos.json", "expert_policy.npz", "girl.json")


def copy_run(source: Path, to: Path) -> Path:
    """A copy of the small trained run that a test may change."""
    to.mkdir()
    for name in RUN_FILES:
        shutil.copyfile(source / name, to / name)
    return to


@pytest.fixture(scope="session")
def evaluated_run(run, batch, tmp_path_factory):
    """A copy of the small run with an evaluation of `sumo` on the tiny batch (run and batch given by
    absolute paths), built once per test run; copy it (`shutil.copytree`) to change it."""
    copy = copy_run(run, tmp_path_factory.mktemp("evaluated") / "run")
    args = ["--batch", Path(batch).resolve(), "--policies", "sumo", "--workers", 0]
    result = apprentice_here("evaluate", "--run", copy.resolve(), *args)
    assert result.returncode == 0, result.stderr
    return copy
