"""bench/reward_test_roads.py's `--d-star`: d* the mean of the good stopped demonstrations' rests (real
SUMO demonstrations), the other constants kept; a bad value refused by argparse before any stage runs."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from bench.reward_test_roads import style_constants
from irl.demo_constants import demo_constants
from sumo_net import RolloutPool
from sumo_net.metrics import stop_distance
from tests.helpers import ROOT, make_set


@pytest.fixture(scope="module")
def demos():
    """12 SUMO demonstrations (2 bad) of the normal style on the shipped road."""
    with RolloutPool(workers=0) as pool:
        return make_set(pool, "normal", episodes=12, bad=2, seed=3)


def test_mean_sets_d_star_to_the_mean_rest_of_the_good_stopped_episodes(demos):
    table = demos.episode_table()
    keep = ((table["label"] == "good") & (table["outcome"] == "stopped")).to_numpy()
    rests = [stop_distance(t) for t, k in zip(demos.trajectories(), keep, strict=True) if k]
    assert 0 < len(rests) < demos.n_episodes
    median, mean = (style_constants(demos, "demos", d) for d in ("median", "mean"))
    assert median == demo_constants(demos, "demos")  # the default: irl.demo_constants' median
    assert mean.d_star == pytest.approx(np.mean(rests), abs=1e-12)
    assert mean.d_star != median.d_star
    assert replace(mean, d_star=median.d_star) == median  # b_c, k, τ and the others kept


def _bench(*options: str) -> subprocess.CompletedProcess:
    environment = dict(os.environ, PYTHONPATH=str(ROOT))
    command = [sys.executable, str(ROOT / "bench" / "reward_test_roads.py"), *options]
    return subprocess.run(command, env=environment, capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    ("options", "says"),
    [
        (["--d-star", "mode", "--constants", "demos"], "invalid choice: 'mode'"),
        (["--d-star", "mean"], "needs --constants demos"),
    ],
)
def test_a_bad_d_star_is_refused_before_any_stage_runs(options, says, tmp_path):
    work = tmp_path / "work"
    result = _bench(*options, "--work", str(work))
    assert result.returncode == 2
    assert says in result.stderr and "Traceback" not in result.stderr
    assert not work.exists()  # refused before the work folder is made
