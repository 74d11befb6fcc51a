"""GIRL's Jacobian accumulated episode by episode equals the dense one; the MLP's scores over every
parameter by `torch.func` match finite differences and, on the last layer, the last-layer scores."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from irl.girl import jacobian, recover
from irl.girl_accumulated import accumulated_jacobian, recover_accumulated
from irl.policy_parameters import PolicyParameters
from sumo_net.env import OBS_FIELDS
from sumo_net.errors import InputError
from tests.irl.test_mlp_policy import random_observations, random_policy


def random_episodes(seed: int, n: int = 12, horizon: int = 9, d: int = 5, q: int = 3):
    """Scores (N, T, d) with padding holding garbage, features (N, T, q), mask with ends of 1..T."""
    rng = np.random.default_rng(seed)
    lengths = rng.integers(1, horizon + 1, n)
    lengths[0] = horizon
    mask = (np.arange(horizon) < lengths[:, None]).astype(float)
    scores = rng.normal(size=(n, horizon, d))
    features = rng.normal(size=(n, horizon, q)) - 0.5
    scores[mask == 0] = np.nan
    return scores, features, mask


def per_episode(scores: np.ndarray, mask: np.ndarray):
    return lambda n: scores[n, : int(mask[n].sum())]


@pytest.mark.parametrize("estimator", ["gpomdp", "reinforce"])
@pytest.mark.parametrize("baseline", [True, False])
@pytest.mark.parametrize("grouped", [True, False])
def test_accumulated_jacobian_equals_the_dense_one(estimator, baseline, grouped):
    scores, features, mask = random_episodes(1)
    groups = np.arange(len(mask)) % 3 if grouped else None
    options = {"estimator": estimator, "baseline": baseline, "groups": groups}
    dense = jacobian(scores, features, 0.9, mask=mask, **options)
    accumulated = accumulated_jacobian(per_episode(scores, mask), features, 0.9, mask, **options)
    np.testing.assert_allclose(accumulated, dense, rtol=1e-12, atol=1e-12)
    assert np.abs(dense).max() > 0.1


def test_accumulated_recover_matches_dense_weights_and_bootstraps_without_baseline():
    """Without baselines the two bootstraps are the same estimator on the same resamples."""
    scores, features, mask = random_episodes(2, n=30)
    options = {"baseline": False, "n_bootstrap": 25, "seed": 4}
    dense = recover(scores, features, 0.95, mask=mask, **options)
    mine = recover_accumulated(per_episode(scores, mask), features, 0.95, mask, **options)
    np.testing.assert_allclose(mine.weights, dense.weights, atol=1e-9)
    np.testing.assert_allclose(mine.intervals, dense.intervals, atol=1e-9)
    with_baseline = recover_accumulated(
        per_episode(scores, mask), features, 0.95, mask, n_bootstrap=25, seed=4
    )
    reference = recover(scores, features, 0.95, mask=mask)
    np.testing.assert_allclose(with_baseline.weights, reference.weights, atol=1e-9)
    assert with_baseline.intervals.shape == (3, 2)
    assert np.all(with_baseline.intervals[:, 0] <= with_baseline.intervals[:, 1] + 1e-12)


def test_accumulated_refuses_bad_episode_scores():
    scores, features, mask = random_episodes(3)
    with pytest.raises(ValueError, match=r"episode 1: scores of shape \(9, 5\)"):
        accumulated_jacobian(lambda n: scores[n], features, 0.9, mask)
    with pytest.raises(ValueError, match="NaN"):
        accumulated_jacobian(lambda n: scores[n, : int(mask[n].sum())] * np.nan, features, 0.9, mask)


def rows_of(seed: int, n: int = 30) -> dict:
    obs = random_observations(n, seed=seed)
    rows = {name: obs[:, i].astype(np.float64) for i, name in enumerate(OBS_FIELDS)}
    rows["pedal"] = np.random.default_rng(seed).uniform(-1, 1, n)
    return rows


def test_all_parameter_scores_match_finite_differences_and_the_last_layer():
    policy = random_policy(5, hidden=(4, 3))
    rows = rows_of(5)
    everything = PolicyParameters("all")
    theta = everything.of(policy)
    score = everything.scores(policy, rows)
    assert score.shape == (30, theta.size) == (30, 14 * 4 + 4 + 4 * 3 + 3 + 3 + 1)
    np.testing.assert_array_equal(everything.of(everything.set(policy, theta)), theta)
    np.testing.assert_allclose(score[:, -4:], PolicyParameters().scores(policy, rows), rtol=1e-12)
    obs = np.column_stack([rows[name] for name in OBS_FIELDS])
    step = 1e-6
    for k in range(theta.size):
        shift = np.eye(theta.size)[k] * step

        def log_density(t):
            mean = everything.set(policy, t).greedy().act_batch(obs)
            return norm.logpdf(rows["pedal"], mean, policy.sigma)

        difference = (log_density(theta + shift) - log_density(theta - shift)) / (2 * step)
        np.testing.assert_allclose(score[:, k], difference, rtol=1e-5, atol=1e-3)


def test_all_parameter_scores_equal_torch_func_per_sample_gradients():
    """The written-out backpropagation of `irl.mlp_scores` against `torch.func.vmap(grad(log π))`."""
    import torch
    from torch.func import grad, vmap

    from irl.mlp_policy import inputs_from_rows

    policy = random_policy(8, hidden=(6, 5, 3))
    rows = rows_of(8, n=50)
    x = torch.from_numpy(inputs_from_rows(rows))
    shapes = [w.shape for w in policy.weights]

    def log_density(theta, row, pedal):
        h, start = row, 0
        for k, (out, fan_in) in enumerate(shapes):
            w = theta[start : start + out * fan_in].view(out, fan_in)
            h = w @ h + theta[start + out * fan_in : start + out * fan_in + out]
            start += out * fan_in + out
            h = torch.relu(h) if k < len(shapes) - 1 else h[0]
        return -0.5 * ((pedal - h) / policy.sigma) ** 2

    theta = torch.from_numpy(PolicyParameters("all").of(policy))
    pedals = torch.from_numpy(rows["pedal"])
    expected = vmap(grad(log_density), in_dims=(None, 0, 0))(theta, x, pedals).numpy()
    np.testing.assert_allclose(policy.all_scores(rows), expected, rtol=1e-12, atol=1e-12)


def test_full_jacobian_of_mlp_episodes_equals_the_dense_one():
    """The small-MLP case of the brief: per-episode full-parameter scores, accumulated = dense."""
    policy = random_policy(6, hidden=(5, 4))
    everything = PolicyParameters("all")
    episodes = [rows_of(10 + n, n=4 + 3 * n) for n in range(5)]
    rng = np.random.default_rng(7)
    features = [rng.normal(size=(len(e["pedal"]), 3)) for e in episodes]
    horizon = max(len(f) for f in features)
    mask = np.array([[t < len(f) for t in range(horizon)] for f in features], dtype=float)
    padded = np.zeros((len(features), horizon, 3))
    dense_scores = np.zeros((len(features), horizon, everything.of(policy).size))
    for n, (rows, f) in enumerate(zip(episodes, features, strict=True)):
        padded[n, : len(f)] = f
        dense_scores[n, : len(f)] = everything.scores(policy, rows)
    groups = np.array([0, 1, 0, 1, 1])
    dense = jacobian(dense_scores, padded, 0.99, mask=mask, groups=groups)
    accumulated = accumulated_jacobian(
        lambda n: everything.scores(policy, episodes[n]), padded, 0.99, mask, groups=groups
    )
    np.testing.assert_allclose(accumulated, dense, rtol=1e-10, atol=1e-12)


def test_unknown_parameter_set_is_refused():
    with pytest.raises(InputError, match="parameters must be one of last_layer, all"):
        PolicyParameters("hidden")
