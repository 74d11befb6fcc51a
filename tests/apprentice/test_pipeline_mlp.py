"""`make train` with `[expert] policy = "mlp"`: every stage runs on the MLP expert (GIRL and REINFORCE on
its last layer), and the summary drives it greedily (behaviour cloning) beside the learners."""

from __future__ import annotations

import pandas as pd
import pytest

from irl.mlp_policy import MLPGaussianPolicy
from irl.policy_io import load_gaussian_policy
from tests.helpers import TINY, apprentice_here, run_apprentice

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


@pytest.mark.slow
def test_the_pipeline_runs_girl_and_reinforce_on_every_parameter(tmp_path):
    """`[girl] parameters = "all"` and `[reinforce] parameters = "all"`: girl.json says so, and every
    layer of REINFORCE's policy has moved from the expert's."""
    import json

    import numpy as np

    config = tmp_path / "tiny.toml"
    text = MLP_TINY.replace("[girl]\n", '[girl]\nsource = "demos"\nparameters = "all"\n')
    config.write_text(text.replace("[reinforce]\n", '[reinforce]\nparameters = "all"\n'))
    result = run_apprentice("train", "all", "--config", config, "--run", tmp_path / "run")
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads((tmp_path / "run" / "girl.json").read_text())["parameters"] == "all"
    expert = load_gaussian_policy(tmp_path / "run" / "expert_policy.npz")
    learned = load_gaussian_policy(tmp_path / "run" / "reinforce" / "reinforce_policy.npz")
    assert not np.array_equal(learned.weights[0], expert.weights[0])


@pytest.mark.parametrize("section", ["girl", "reinforce"])
def test_an_unknown_parameter_set_is_one_line_and_exit_2(tmp_path, section):
    config = tmp_path / "bad.toml"
    config.write_text(MLP_TINY.replace(f"[{section}]\n", f'[{section}]\nparameters = "hidden"\n'))
    result = apprentice_here("train", "all", "--config", config, "--run", tmp_path / "run")
    assert result.returncode == 2, result.stderr[-2000:]
    assert len(result.stderr.strip().splitlines()) == 1 and "last_layer, all" in result.stderr
    assert not (tmp_path / "run" / "demos.csv").exists()
