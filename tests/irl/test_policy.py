"""irl.policy: the linear-Gaussian policy's score ∇θ log N(a | θᵀφ, σ²)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from irl.policy import LinearGaussianPolicy, gaussian_score

THETA = np.array([0.2, -0.5, 0.05, 3.0, 0.1])


def policy_data(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Features (50, 5) with an intercept and columns of different scales, and actions (50,)."""
    rng = np.random.default_rng(seed)
    phi = np.column_stack([np.ones(50), rng.normal(size=(50, 4)) * [1.0, 10.0, 0.1, 3.0]])
    return phi, phi @ THETA + 0.7 * rng.normal(size=50)


def test_score_matches_finite_difference_of_log_density() -> None:
    phi, actions = policy_data(6)
    theta = THETA + 0.1
    sigma = 0.9
    score = gaussian_score(phi, actions, theta, sigma)
    assert score.shape == phi.shape
    step = 1e-6
    for k in range(theta.size):
        shift = np.eye(theta.size)[k] * step
        difference = (
            norm.logpdf(actions, phi @ (theta + shift), sigma)
            - norm.logpdf(actions, phi @ (theta - shift), sigma)
        ) / (2.0 * step)
        np.testing.assert_allclose(score[:, k], difference, rtol=1e-6, atol=1e-6)


def test_score_rejects_nonpositive_sigma() -> None:
    with pytest.raises(ValueError):
        gaussian_score(np.ones((2, 1)), np.ones(2), np.ones(1), 0.0)


def test_act_batch_equals_one_observation_at_a_time() -> None:
    """Bit for bit, noise included: the vector env's episodes equal the single env's."""
    from irl.policy_features import batch_state_features, single_state_features

    rng = np.random.default_rng(0)
    n = 2000
    limits = rng.choice([30 / 3.6, 40 / 3.6, 60 / 3.6, 80 / 3.6], (n, 2))
    obs = np.column_stack(
        [rng.uniform(0, 30, n), rng.uniform(-5, 3, n), rng.uniform(-1, 900, n), limits,
         rng.uniform(0, 1000, n)]
    ).astype(np.float32)  # fmt: skip
    expected = np.array([single_state_features(row) for row in obs])
    np.testing.assert_array_equal(batch_state_features(obs), expected)
    policy = LinearGaussianPolicy(rng.normal(size=9), 0.05)
    seeds = range(n)
    one = [policy(row, np.random.default_rng(s)) for row, s in zip(obs, seeds, strict=True)]
    batch = policy.act_batch(obs, [np.random.default_rng(s) for s in seeds])
    np.testing.assert_array_equal(batch, one)
    greedy = policy.greedy()
    np.testing.assert_array_equal(greedy.act_batch(obs, []), [greedy(row, None) for row in obs])
