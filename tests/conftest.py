"""Shared fixtures: scenarios built once per session, one live env per test module (helpers that are
not fixtures are in `tests/helpers.py`)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_net import DEFAULT_SCENARIO, Scenario, StopSignEnv
from sumo_net.build import RoadLayout, build_scenario, parse_limits
from tests.helpers import SMALL_FAMILY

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
