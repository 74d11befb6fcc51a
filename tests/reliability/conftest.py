"""Fixtures of the reliability tests: the small trained run and tiny batch of
`tests/apprentice/test_evaluation.py` (12 demonstrations, the expert, a girl.json), and a copy of the
run holding an evaluation."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.apprentice.test_evaluation import batch, run  # noqa: F401 (fixtures)
from tests.reliability.helpers import apprentice

RUN_FILES = ("demos.csv", "demos.json", "expert_policy.npz", "girl.json")


def copy_run(source: Path, to: Path) -> Path:
    """A copy of the small trained run that a test may change."""
    to.mkdir()
    for name in RUN_FILES:
        shutil.copyfile(source / name, to / name)
    return to


@pytest.fixture(scope="module")
def evaluated_run(run, batch, tmp_path_factory):  # noqa: F811
    """A copy of the small run with an evaluation of `sumo` on the tiny batch (run and batch given by
    absolute paths); copy it (`shutil.copytree`) to change it."""
    copy = copy_run(run, tmp_path_factory.mktemp("evaluated") / "run")
    result = apprentice(
        "evaluate", "--run", copy.resolve(), "--batch", Path(batch).resolve(), "--policies", "sumo"
    )
    assert result.returncode == 0, result.stderr
    return copy
