"""The expert's linear-Gaussian policy: features, maximum likelihood on SUMO demos, its check."""

import numpy as np
import pytest

from irl.expert_fit import fit_expert, stop_check
from irl.policy import LinearGaussianPolicy
from irl.policy_features import NAMES, features_from_observations, single_state_features
from sumo_net import RolloutPool
from tests.helpers import apprentice_here, make_set


@pytest.fixture(scope="module")
def demos():
    with RolloutPool(workers=0) as pool:
        return make_set(pool, "normal", episodes=150, bad=30, seed=0)


def test_nine_features_one_formula_for_floats_and_arrays():
    rng = np.random.default_rng(0)
    obs = np.column_stack(
        [rng.uniform(0, 25, 50), rng.uniform(-5, 3, 50), rng.uniform(-1, 600, 50),
         np.full(50, 16.67), rng.choice([11.11, 16.67], 50), rng.uniform(0, 1000, 50)]
    )  # fmt: skip
    table = features_from_observations(obs)
    assert table.shape == (50, len(NAMES)) == (50, 9)
    np.testing.assert_allclose(table, [single_state_features(o) for o in obs], rtol=1e-12)
    assert np.all(np.isfinite(table))


def test_the_features_read_the_road_ahead():
    """Above the next limit its start is an IDM obstacle; within its IDM gap it is the desired speed."""
    far, near = 800.0, 30.0  # m to the next limit (80 → 50 km/h); the stop line 600 m away
    v80, v50 = 80 / 3.6, 50 / 3.6
    obs = np.array([[v80, 0.0, 600.0, v80, v50, far], [v80, 0.0, 600.0, v80, v50, near],
                    [v50, 0.0, 600.0, v80, v50, near], [v50, 0.0, 600.0, v50, v50, 1000.0]])  # fmt: skip
    phi = dict(zip(NAMES, features_from_observations(obs).T, strict=True))
    assert phi["idm_limit"][0] < 0.1 < 1.0 < phi["idm_limit"][1]  # brake harder the nearer it is
    assert phi["idm_limit"][2] == phi["idm_limit"][3] == 0.0  # at the next limit: nothing to brake for
    assert phi["overspeed_ahead"][0] == 0.0 < phi["overspeed_ahead"][1]  # near: 80 is over v0 = 50
    assert phi["idm_free_ahead"][2] == phi["idm_free_ahead"][3] == 0.0  # cruising at v0 = 50
    assert phi["drag"][0] > phi["drag"][3]  # cruising at 80 takes more pedal than at 50


def test_policy_fitted_on_good_episodes_passes_the_stop_check(demos):
    fit = fit_expert(demos, "good")
    assert fit.r2 > 0.9 and 0 < fit.policy.sigma < 0.1
    with RolloutPool(workers=0) as pool:
        table = stop_check(fit.policy, pool)
        table_all = stop_check(fit_expert(demos, "all").policy, pool)
    assert list(table["start_kmh"]) == [30.0, 45.0, 60.0, 70.0]
    assert table["success"].all(), table
    assert len(table_all) == 4  # reported, not required to pass


def test_policy_save_load_round_trip(demos, tmp_path):
    policy = fit_expert(demos, "good").policy
    policy.save(tmp_path / "expert_policy.npz")
    back = LinearGaussianPolicy.load(tmp_path / "expert_policy.npz")
    np.testing.assert_array_equal(back.theta, policy.theta)
    assert back.sigma == policy.sigma and back.info["fit_on"] == "good"


def test_irl_policy_command(demos, tmp_path):
    demos.save(tmp_path / "demos.csv")
    result = apprentice_here(
        "irl", "policy", "--demos", tmp_path / "demos.csv", "--out", tmp_path / "p.npz", "--workers", 0
    )
    assert result.returncode == 0, result.stderr
    assert "R²" in result.stdout and "the check passes" in result.stdout
    missing = apprentice_here(
        "irl", "policy", "--demos", tmp_path / "none.csv", "--out", tmp_path / "q.npz"
    )
    assert missing.returncode == 2 and len(missing.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("features", ["paper", "smooth"])
def test_girl_on_the_default_set_reports_weights_intervals_and_conditioning(demos, tmp_path, features):
    import json

    demos.save(tmp_path / "demos.csv")
    out = tmp_path / "girl.json"
    args = ["irl", "fit", "--demos", tmp_path / "demos.csv", "--features", features, "--bootstrap", "20"]
    result = apprentice_here(*args, "--out", out, "--workers", 0)
    assert result.returncode == 0, result.stderr
    girl = json.loads(out.read_text())
    weights = np.array(list(girl["weights"].values()))
    assert np.all(weights >= 0) and weights.sum() == pytest.approx(1.0)
    intervals = np.array(girl["intervals"])
    assert intervals.shape == (3, 2) and np.all(intervals[:, 0] <= intervals[:, 1] + 1e-12)
    assert max(girl["column_norms"]) == pytest.approx(1.0)
    assert len(girl["singular_values"]) == 3 - len(girl["dropped"])  # a dead hinge column is dropped
    assert "0.5512" in result.stdout  # the paper's ω, for reference


def test_full_bootstrap_of_rollout_gradients_is_refused_in_one_line(demos, tmp_path):
    demos.save(tmp_path / "demos.csv")
    args = ["irl", "fit", "--demos", tmp_path / "demos.csv", "--source", "rollouts"]
    result = apprentice_here(*args, "--bootstrap-mode", "full", "--out", tmp_path / "girl.json")
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1
    assert "--source demos" in result.stderr and not (tmp_path / "girl.json").exists()


def test_girl_from_rollouts_of_the_expert(demos):
    from irl.girl_inputs import girl_inputs
    from irl.reward_fit import fit_girl

    policy = fit_expert(demos, "good").policy
    small = demos.select(np.arange(demos.n_episodes) < 20)
    with RolloutPool(workers=0) as pool:
        inputs = girl_inputs(small, policy, "smooth", "rollouts", pool=pool)
    assert inputs.scores.shape[:2] == inputs.mask.shape and inputs.scores.shape[0] == 20
    speeds = small.episode_table()["initial_speed"]
    np.testing.assert_allclose(np.unique(inputs.groups), np.linspace(speeds.min(), speeds.max(), 5))
    result = fit_girl(inputs)
    assert result.weights.sum() == pytest.approx(1.0)
