"""Demonstration sets of the three styles, made once for the demos tests."""

from __future__ import annotations

import pandas as pd
import pytest

from irl.demos.dataset import DemoSet
from irl.demos.summary import episode_metrics
from sumo_net import RolloutPool
from tests.helpers import make_set

STYLES = ("normal", "aggressive", "conservative")


@pytest.fixture(scope="module")
def sets() -> dict[str, DemoSet]:
    with RolloutPool(workers=0) as pool:
        return {style: make_set(pool, style, episodes=18, bad=6, seed=1) for style in STYLES}


@pytest.fixture(scope="module")
def metrics(sets) -> dict[str, pd.DataFrame]:
    return {style: episode_metrics(demos) for style, demos in sets.items()}
