"""Shared fixtures (helpers that are not fixtures are in `tests/helpers.py`).

Built once per test run (per pytest-xdist worker: each worker is a process of its own), so that tests
share them rather than each building or training its own; treat them as read-only and copy a folder
(`shutil.copytree`, or `tests.reliability.conftest.copy_run`) before changing it:
- `default_scenario`, `limit_drop_scenario`: the shipped road loaded, and a built road with a drop;
- `small_family`: a family file of short roads (`tests.helpers.SMALL_FAMILY`);
- `run`: a small trained run folder (12 SUMO demonstrations, the expert fitted on them, a girl.json of
  fixed weights); `batch`: a tiny evaluation batch of two roads for it.
Per test module: `env`, one live `StopSignEnv` (libsumo allows one simulation per process, and a
module's tests run in one worker).

Cheap by default: call the CLI in the test's process (`tests.helpers.apprentice_here`) unless the test
is about the command's process (signals, exit codes at a kill, its workers: `run_apprentice`), and roll
out in this process (`RolloutPool(workers=0)`, `workers = 0`, `--workers 0`) unless the pool is tested:
each new interpreter costs seconds of imports. Long end-to-end checks: `@pytest.mark.slow`.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_net import DEFAULT_SCENARIO, Scenario, StopSignEnv
from sumo_net.build import RoadLayout, build_scenario, parse_limits
from tests.helpers import SMALL_FAMILY, write_fixed_girl

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def default_scenario() -> Scenario:
    return Scenario.load(DEFAULT_SCENARIO)


@pytest.fixture(scope="session")
def limit_drop_scenario(tmp_path_factory) -> Scenario:
    """The issue's built road: stop line at 250 m, 60 km/h, then 40 km/h from 150 m."""
    out = tmp_path_factory.mktemp("scenarios") / "drop"
    layout = RoadLayout(approach=250.0, after=100.0, limits=parse_limits(["0:60", "150:40"]))
    return build_scenario(out, layout)


@pytest.fixture(scope="module")
def env():
    environment = StopSignEnv()
    yield environment
    environment.close()


@pytest.fixture(scope="session")
def small_family(tmp_path_factory) -> Path:
    """The file of `SMALL_FAMILY`."""
    path = tmp_path_factory.mktemp("families") / "small.toml"
    path.write_text(SMALL_FAMILY)
    return path


@pytest.fixture
def one_torch_thread():
    """Torch on one thread, as DDPG trains (`DDPGConfig.torch_threads`): for 64-wide layers on a
    shared machine more threads only contend."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


TINY_BATCH = """
name = "tiny"
[[case]]
id = "road-60"
family = "seen"
speed_kmh = 60
scenario = "{scenario}"
[[grid]]
family = "unseen"
speeds_kmh = [50]
approach_m = [150]
limits = [[0, 60], [70, 40]]
"""


@pytest.fixture(scope="session")
def run(tmp_path_factory):
    """A small run: 12 SUMO demonstrations, the expert fitted on them, a girl.json with fixed weights.
    The demonstrations run in this process (workers 0): starting a pool of worker processes costs
    seconds, more than these 12 episodes."""
    from irl.demos.dataset import DemoSet
    from irl.demos.generate import DemoSpec, generate_demos
    from irl.expert_fit import fit_expert

    folder = tmp_path_factory.mktemp("run")
    generate_demos(DemoSpec("normal", 12, 2, (30.0, 70.0)), 0, folder / "demos.csv", ["test"])
    fit_expert(DemoSet.load(folder / "demos.csv"), "good").policy.save(folder / "expert_policy.npz")
    write_fixed_girl(folder)
    return folder


@pytest.fixture(scope="session")
def batch(tmp_path_factory):
    """Two cases: the shipped road from a folder, and a built 150 m road with a limit drop."""
    path = tmp_path_factory.mktemp("batch") / "tiny.toml"
    path.write_text(TINY_BATCH.format(scenario=DEFAULT_SCENARIO))
    return path
