"""The package as pip installs it (a wheel, not the source tree): its default config and batches, its
road; and what pyproject declares for the optional imports."""

import re
import subprocess
import sys
import tomllib

import pytest

from tests.helpers import ROOT

PROBE = """
from apprentice.config import load_config
from apprentice.evaluation.batch import DEFAULT_BATCH, load_batch
from apprentice.pipeline import DEFAULT_CONFIG
from sumo_net import DEFAULT_SCENARIO
load_config(DEFAULT_CONFIG), load_batch(DEFAULT_BATCH)
print(DEFAULT_CONFIG, DEFAULT_BATCH, DEFAULT_SCENARIO, sep="\\n")
"""


@pytest.mark.slow
def test_an_installed_wheel_finds_its_default_config_and_batch(tmp_path):
    wheels, target = tmp_path / "wheels", tmp_path / "site"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    build = [*pip, "wheel", "--no-deps", "--no-build-isolation", "-w", wheels, ROOT]
    subprocess.run(build, check=True, capture_output=True)
    (wheel,) = wheels.glob("*.whl")
    subprocess.run([*pip, "install", "--no-deps", "--target", target, wheel], check=True)
    env = {"PYTHONPATH": str(target), "PATH": "/usr/bin:/bin"}
    probe = subprocess.run(
        [sys.executable, "-c", PROBE], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert probe.returncode == 0, probe.stderr
    paths = probe.stdout.split()
    assert len(paths) == 3 and all(path.startswith(str(target)) for path in paths), paths


def test_every_optional_import_is_declared_in_an_extra():
    """pyarrow (metrics.parquet), moviepy (videos), stable-baselines3 (examples/, bench/)."""
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    specs = [spec for group in extras.values() for spec in group]
    declared = {re.split(r"[<>=\[ ]", spec)[0] for spec in specs}
    assert {"pyarrow", "moviepy", "stable-baselines3"} <= declared
