"""irl.expert_fit's likelihood: Gaussian and censored (Tobit) MLE of a ~ N(θᵀφ, σ²)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from irl.expert_fit import fit_linear_gaussian

N_SAMPLES = 20_000
THETA = np.array([0.2, -0.5, 0.05, 3.0, 0.1])
SIGMA = 0.7
CLIP = (-1.0, 1.5)
N_STANDARD_ERRORS = 4.0


def policy_data(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Features (n, 5) with an intercept and columns of very different scales, and actions (n,)."""
    rng = np.random.default_rng(seed)
    phi = np.column_stack([np.ones(N_SAMPLES), rng.normal(size=(N_SAMPLES, 4)) * [1.0, 10.0, 0.1, 3.0]])
    return phi, phi @ THETA + SIGMA * rng.normal(size=N_SAMPLES)


def censored_log_likelihood(
    params: np.ndarray, phi: np.ndarray, actions: np.ndarray, clip: tuple[float, float]
) -> float:
    """Independent Tobit log-likelihood at params = (θ, σ), written with scipy.stats."""
    theta, sigma = params[:-1], params[-1]
    mean = phi @ theta
    lo, hi = clip
    lower, upper = actions <= lo, actions >= hi
    inside = ~(lower | upper)
    return float(
        norm.logpdf(actions[inside], mean[inside], sigma).sum()
        + norm.logcdf((lo - mean[lower]) / sigma).sum()
        + norm.logsf((hi - mean[upper]) / sigma).sum()
    )


def numerical_standard_errors(loglik, params: np.ndarray) -> np.ndarray:
    """Standard errors from the inverse of the observed information (central differences)."""
    k = params.size
    steps = 1e-4 * np.maximum(np.abs(params), 1.0)
    hessian = np.empty((k, k))
    for i in range(k):
        for j in range(k):
            ei = np.eye(k)[i] * steps[i]
            ej = np.eye(k)[j] * steps[j]
            hessian[i, j] = (
                loglik(params + ei + ej)
                - loglik(params + ei - ej)
                - loglik(params - ei + ej)
                + loglik(params - ei - ej)
            ) / (4.0 * steps[i] * steps[j])
    return np.sqrt(np.diag(np.linalg.inv(-hessian)))


def test_ols_recovers_theta_and_sigma_within_standard_errors() -> None:
    phi, actions = policy_data()
    fit = fit_linear_gaussian(phi, actions)
    theta_se = fit.sigma * np.sqrt(np.diag(np.linalg.inv(phi.T @ phi)))
    sigma_se = fit.sigma / np.sqrt(2.0 * N_SAMPLES)
    assert np.all(np.abs(fit.theta - THETA) < N_STANDARD_ERRORS * theta_se)
    assert abs(fit.sigma - SIGMA) < N_STANDARD_ERRORS * sigma_se
    assert fit.n == N_SAMPLES
    assert fit.n_censored == 0


def test_ols_matches_least_squares_and_gaussian_likelihood() -> None:
    phi, actions = policy_data(1)
    fit = fit_linear_gaussian(phi, actions)
    theta = np.linalg.lstsq(phi, actions, rcond=None)[0]
    residual = actions - phi @ theta
    np.testing.assert_allclose(fit.theta, theta, rtol=1e-10, atol=1e-12)
    assert fit.sigma == pytest.approx(np.sqrt(np.mean(residual**2)), rel=1e-12)
    loglik = norm.logpdf(actions, phi @ theta, fit.sigma).sum()
    assert fit.log_likelihood == pytest.approx(loglik, rel=1e-12)
    r2 = 1.0 - np.sum(residual**2) / np.sum((actions - actions.mean()) ** 2)
    assert fit.r2 == pytest.approx(r2, rel=1e-12)


def test_tobit_recovers_truth_where_ols_on_clipped_actions_is_biased() -> None:
    phi, actions = policy_data(2)
    clipped = np.clip(actions, *CLIP)
    fit = fit_linear_gaussian(phi, clipped, clip=CLIP)
    assert fit.n_censored == np.count_nonzero((clipped <= CLIP[0]) | (clipped >= CLIP[1]))
    assert fit.n_censored > 0.15 * N_SAMPLES

    def loglik(params: np.ndarray) -> float:
        return censored_log_likelihood(params, phi, clipped, CLIP)

    estimate = np.append(fit.theta, fit.sigma)
    truth = np.append(THETA, SIGMA)
    assert fit.log_likelihood == pytest.approx(loglik(estimate), rel=1e-10)
    standard_errors = numerical_standard_errors(loglik, estimate)
    assert np.all(np.abs(estimate - truth) < N_STANDARD_ERRORS * standard_errors)

    ols = fit_linear_gaussian(phi, clipped)
    ols_error = np.abs(np.append(ols.theta, ols.sigma) - truth)
    assert np.max(ols_error / standard_errors) > 5.0 * N_STANDARD_ERRORS


def test_tobit_is_a_maximum_of_the_censored_likelihood() -> None:
    phi, actions = policy_data(3)
    clipped = np.clip(actions, *CLIP)
    fit = fit_linear_gaussian(phi, clipped, clip=CLIP)
    best = np.append(fit.theta, fit.sigma)
    rng = np.random.default_rng(0)
    for _ in range(10):
        moved = best + 1e-3 * rng.normal(size=best.size)
        assert censored_log_likelihood(moved, phi, clipped, CLIP) < fit.log_likelihood


def test_clip_without_censored_points_is_ols() -> None:
    phi, actions = policy_data(4)
    wide = (actions.min() - 1.0, actions.max() + 1.0)
    clipped_fit = fit_linear_gaussian(phi, actions, clip=wide)
    plain_fit = fit_linear_gaussian(phi, actions)
    assert clipped_fit.n_censored == 0
    np.testing.assert_allclose(clipped_fit.theta, plain_fit.theta, rtol=1e-12)
    assert clipped_fit.sigma == pytest.approx(plain_fit.sigma, rel=1e-12)


@pytest.mark.parametrize("clip", [None, CLIP])
def test_rank_deficient_features_give_minimum_norm_theta(clip: tuple[float, float] | None) -> None:
    phi, actions = policy_data(5)
    if clip is not None:
        actions = np.clip(actions, *clip)
    full = fit_linear_gaussian(phi, actions, clip=clip)
    duplicated = np.column_stack([phi, phi[:, 1]])
    fit = fit_linear_gaussian(duplicated, actions, clip=clip)
    np.testing.assert_allclose(duplicated @ fit.theta, phi @ full.theta, rtol=1e-8, atol=1e-8)
    assert fit.theta[1] == pytest.approx(fit.theta[-1], rel=1e-8)
    assert fit.sigma == pytest.approx(full.sigma, rel=1e-8)
    assert fit.log_likelihood == pytest.approx(full.log_likelihood, rel=1e-10)


@pytest.mark.parametrize(
    ("phi", "actions", "clip"),
    [
        (np.ones(4), np.ones(4), None),
        (np.ones((4, 2)), np.ones(3), None),
        (np.full((4, 2), np.nan), np.ones(4), None),
        (np.ones((4, 1)), np.array([0.0, 1.0, 2.0, 3.0]), (0.5, 2.0)),
        (np.ones((4, 1)), np.array([0.0, 1.0, 2.0, 3.0]), (2.0, 1.0)),
        (np.ones((4, 1)), np.array([0.0, 0.0, 3.0, 3.0]), (0.0, 3.0)),
        (np.column_stack([np.ones(3), [1.0, 2.0, 3.0]]), np.array([1.0, 2.0, 3.0]), None),
    ],
)
def test_invalid_inputs_raise(
    phi: np.ndarray, actions: np.ndarray, clip: tuple[float, float] | None
) -> None:
    with pytest.raises(ValueError):
        fit_linear_gaussian(phi, actions, clip=clip)
