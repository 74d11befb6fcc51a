"""`make train` with `[expert] policy = "mlp"`: every stage runs on the MLP expert (GIRL and REINFORCE on
its last layer), and the summary drives it greedily (behaviour cloning) beside the learners."""

from __future__ import annotations

import pandas as pd
import pytest

from irl.mlp_policy import MLPGaussianPolicy
from irl.policy_io import load_gaussian_policy
from tests.apprentice.test_pipeline import TINY
from tests.helpers import run_apprentice

MLP_TINY = TINY + '[expert]\npolicy = "mlp"\nhidden = [16]\n'


@pytest.mark.slow
def test_the_pipeline_runs_on_an_mlp_expert(tmp_path):
    config = tmp_path / "tiny.toml"
    config.write_text(MLP_TINY.replace("[girl]\n", '[girl]\nsource = "demos"\n'))
    result = run_apprentice("train", "all", "--config", config, "--run", tmp_path / "run")
    assert result.returncode == 0, result.stderr[-3000:]
    for name in ("expert_policy.npz", "reinforce/reinforce_policy.npz"):
        assert isinstance(load_gaussian_policy(tmp_path / "run" / name), MLPGaussianPolicy), name
    summary = pd.read_csv(tmp_path / "run" / "summary.csv")
    assert {"expert", "reinforce", "ddpg"} <= set(summary["policy"])
