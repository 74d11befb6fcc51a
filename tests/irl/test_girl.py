"""Tests of irl.girl: GIRL on the linear-quadratic regulator of Pirotta & Restelli (2016), the
estimators against plain loop implementations and the exact LQR gradient, padding, dropping,
bootstrap and input validation."""

from __future__ import annotations

import numpy as np
import pytest

from irl.girl import DROP_TOLERANCE, jacobian, recover, reward_weights
from irl.simplex import minimize_on_simplex
from tests.irl.lqr import (
    GAMMA,
    HORIZON,
    N_EPISODES,
    NOISE_VARIANCE,
    TRUE_WEIGHTS,
    X0,
    cost_matrices,
    simulate_lqr,
)

ESTIMATORS = ("gpomdp", "reinforce")


def exact_expected_features(theta: np.ndarray, x0: float = X0) -> np.ndarray:
    """E[Σ_{t<T} γ^t ϕ_i] (n,) under u_j ~ N(θ_j x_j, 0.1), from the exact second moments.

    m_{t+1} = (1 + θ)² m_t + σ², m_0 = x₀², E[u²] = θ² m + σ².
    """
    q_diag, r_diag = cost_matrices(theta.size)
    m = np.full(theta.size, x0**2)
    total = np.zeros(theta.size)
    for t in range(HORIZON):
        total -= GAMMA**t * (q_diag @ m + r_diag @ (theta**2 * m + NOISE_VARIANCE))
        m = (1.0 + theta) ** 2 * m + NOISE_VARIANCE
    return total


def exact_jacobian(theta: np.ndarray, step: float = 1e-6, x0: float = X0) -> np.ndarray:
    """∂/∂θ_k E[Σ_t γ^t ϕ_i] (d, q) by central differences of the exact expectation."""
    rows = []
    for k in range(theta.size):
        shift = np.eye(theta.size)[k] * step
        rows.append(
            (exact_expected_features(theta + shift, x0) - exact_expected_features(theta - shift, x0))
            / (2.0 * step)
        )
    return np.array(rows)


def reference_terms(
    scores: np.ndarray, features: np.ndarray, gamma: float, estimator: str, baseline: bool
) -> np.ndarray:
    """Per-episode gradient terms (N, d, q) written as plain loops over steps; their mean is J."""
    n_episodes, horizon, d = scores.shape
    q = features.shape[2]
    terms = np.zeros((n_episodes, d, q))
    if estimator == "reinforce":
        total_score = scores.sum(axis=1)
        returns = sum(gamma**t * features[:, t] for t in range(horizon))
        for k in range(d):
            for i in range(q):
                b = 0.0
                if baseline and np.sum(total_score[:, k] ** 2) > 0:
                    b = np.sum(total_score[:, k] ** 2 * returns[:, i]) / np.sum(total_score[:, k] ** 2)
                terms[:, k, i] = total_score[:, k] * (returns[:, i] - b)
        return terms
    for t in range(horizon):
        credit = sum(scores[:, step] for step in range(t + 1))
        reward = gamma**t * features[:, t]
        for k in range(d):
            for i in range(q):
                b = 0.0
                if baseline and np.sum(credit[:, k] ** 2) > 0:
                    b = np.sum(credit[:, k] ** 2 * reward[:, i]) / np.sum(credit[:, k] ** 2)
                terms[:, k, i] += credit[:, k] * (reward[:, i] - b)
    return terms


@pytest.mark.parametrize("estimator", ESTIMATORS)
@pytest.mark.parametrize("n", [2, 3])
def test_lqr_weights_are_recovered(n: int, estimator: str) -> None:
    omega = TRUE_WEIGHTS[n]
    scores, features, _ = simulate_lqr(omega, N_EPISODES, seed=0)
    result = recover(scores, features, GAMMA, estimator=estimator)
    assert np.linalg.norm(result.weights - omega) < 0.05
    assert result.dropped == ()
    assert result.weights.sum() == pytest.approx(1.0)


@pytest.mark.parametrize("estimator", ESTIMATORS)
@pytest.mark.parametrize("n", [2, 3])
def test_baseline_makes_recovery_much_more_accurate(n: int, estimator: str) -> None:
    # Returns are ~ −10³ with a large common offset; without a baseline that offset multiplies the
    # zero-mean score and swamps the Jacobian with noise. Averaged over seeds, the error without
    # the baseline is many times the error with it (and fails the 0.05 recovery criterion).
    omega = TRUE_WEIGHTS[n]
    errors = {True: [], False: []}
    for seed in range(1, 4):
        scores, features, _ = simulate_lqr(omega, N_EPISODES, seed)
        for use_baseline in (True, False):
            weights = recover(scores, features, GAMMA, estimator=estimator, baseline=use_baseline)
            errors[use_baseline].append(np.linalg.norm(weights.weights - omega))
    with_baseline, without_baseline = np.mean(errors[True]), np.mean(errors[False])
    assert without_baseline > 5.0 * with_baseline
    assert without_baseline > 0.05


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_jacobian_matches_exact_lqr_gradient_and_baseline_reduces_its_variance(
    estimator: str,
) -> None:
    omega = TRUE_WEIGHTS[3]
    scores, features, theta = simulate_lqr(omega, N_EPISODES, seed=4)
    exact = exact_jacobian(theta)
    # The expert is optimal for ω*: its exact gradient for ω* vanishes (up to the horizon cut).
    assert np.linalg.norm(exact @ omega) < 1e-3 * np.linalg.norm(exact)
    np.testing.assert_allclose(minimize_on_simplex(exact.T @ exact), omega, atol=1e-3)
    standard_errors = {}
    for use_baseline in (True, False):
        terms = reference_terms(scores, features, GAMMA, estimator, use_baseline)
        estimate = jacobian(scores, features, GAMMA, estimator=estimator, baseline=use_baseline)
        np.testing.assert_allclose(estimate, terms.mean(axis=0), rtol=1e-9, atol=1e-9)
        standard_errors[use_baseline] = terms.std(axis=0, ddof=1) / np.sqrt(N_EPISODES)
        assert np.all(np.abs(estimate - exact) < 5.0 * standard_errors[use_baseline])
    assert np.all(standard_errors[True] < standard_errors[False])


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_grouped_baselines_are_unbiased_and_remove_the_spread_between_start_states(
    estimator: str,
) -> None:
    # Half the episodes start at x₀ = 3, half at x₀ = 15: the returns differ mostly by the start.
    omega = TRUE_WEIGHTS[3]
    starts = np.repeat([3.0, 15.0], N_EPISODES // 2)
    scores, features, theta = simulate_lqr(omega, N_EPISODES, seed=6, x0=starts)
    exact = 0.5 * (exact_jacobian(theta, x0=3.0) + exact_jacobian(theta, x0=15.0))
    errors = {}
    for groups in (None, starts):
        estimate = jacobian(scores, features, GAMMA, estimator=estimator, groups=groups)
        errors[groups is None] = np.linalg.norm(estimate - exact) / np.linalg.norm(exact)
    assert errors[False] < 0.15  # seeds 0–5: 0.02–0.11 with groups, 0.47–1.5 without
    assert errors[False] < 0.25 * errors[True]


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_grouped_jacobian_is_the_size_weighted_mean_of_each_groups_own(estimator: str) -> None:
    rng = np.random.default_rng(8)
    scores, features = rng.normal(size=(12, 7, 3)), rng.normal(size=(12, 7, 2))
    groups = np.array(list("abcabcaabbcc"))
    parts = [
        np.sum(groups == g)
        * jacobian(scores[groups == g], features[groups == g], 0.9, estimator=estimator)
        for g in "abc"
    ]
    grouped = jacobian(scores, features, 0.9, estimator=estimator, groups=groups)
    np.testing.assert_allclose(grouped, sum(parts) / 12, rtol=1e-12, atol=1e-12)
    one_group = jacobian(scores, features, 0.9, estimator=estimator, groups=np.zeros(12))
    np.testing.assert_allclose(one_group, jacobian(scores, features, 0.9, estimator=estimator))
    with pytest.raises(ValueError, match="one label per episode"):
        jacobian(scores, features, 0.9, groups=groups[:5])


@pytest.mark.parametrize("baseline", [True, False])
@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_estimators_match_loop_reference_on_random_data(estimator: str, baseline: bool) -> None:
    rng = np.random.default_rng(5)
    scores = rng.normal(size=(7, 6, 3))
    features = rng.normal(size=(7, 6, 3))
    # Zero baseline denominators: component 0 has no score at t = 0 (G(PO)MDP), component 2 none
    # at all (both estimators).
    scores[:, 0, 0] = 0.0
    scores[:, :, 2] = 0.0
    expected = reference_terms(scores, features, 0.8, estimator, baseline).mean(axis=0)
    estimate = jacobian(scores, features, 0.8, estimator=estimator, baseline=baseline)
    np.testing.assert_allclose(estimate, expected, rtol=1e-12, atol=1e-12)


def test_single_feature_jacobian_is_the_column_of_the_full_one() -> None:
    scores, features, _ = simulate_lqr(TRUE_WEIGHTS[3], 200, seed=6)
    full = jacobian(scores, features, GAMMA)
    for i in range(3):
        single = jacobian(scores, features[..., i : i + 1], GAMMA)
        assert single.shape == (3, 1)
        np.testing.assert_allclose(single[:, 0], full[:, i], rtol=1e-12)


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_masked_garbage_padding_equals_zero_padding(estimator: str) -> None:
    scores, features, _ = simulate_lqr(TRUE_WEIGHTS[2], 300, seed=7)
    rng = np.random.default_rng(8)
    lengths = rng.integers(10, HORIZON + 1, size=scores.shape[0])
    mask = np.arange(HORIZON)[None, :] < lengths[:, None]
    padded = ~mask
    zero_scores = np.where(mask[..., None], scores, 0.0)
    zero_features = np.where(mask[..., None], features, 0.0)
    garbage_scores, garbage_features = scores.copy(), features.copy()
    garbage = rng.choice([np.nan, np.inf, -np.inf, 1e300, -1e300], size=garbage_scores.shape)
    garbage_scores[padded] = garbage[padded]
    garbage_features[padded] = 1e300
    garbage_features[padded, 0] = np.nan
    kwargs = {"estimator": estimator, "n_bootstrap": 20, "seed": 0}
    reference = recover(zero_scores, zero_features, GAMMA, **kwargs)
    for result in (
        recover(garbage_scores, garbage_features, GAMMA, mask=mask.astype(int), **kwargs),
        recover(zero_scores, zero_features, GAMMA, mask=mask, **kwargs),
    ):
        np.testing.assert_array_equal(result.jacobian, reference.jacobian)
        np.testing.assert_array_equal(result.weights, reference.weights)
        np.testing.assert_array_equal(result.intervals, reference.intervals)


@pytest.mark.parametrize("estimator", ESTIMATORS)
def test_never_active_feature_is_dropped(estimator: str) -> None:
    omega = TRUE_WEIGHTS[2]
    scores, features, _ = simulate_lqr(omega, N_EPISODES, seed=9)
    with_zero = np.insert(features, 1, 0.0, axis=2)
    result = recover(scores, with_zero, GAMMA, estimator=estimator, n_bootstrap=10, seed=1)
    plain = recover(scores, features, GAMMA, estimator=estimator)
    assert result.dropped == (1,)
    assert result.weights[1] == 0.0
    assert result.column_norms[1] < DROP_TOLERANCE
    np.testing.assert_allclose(result.weights[[0, 2]], plain.weights, rtol=1e-12)
    np.testing.assert_array_equal(result.intervals[1], [0.0, 0.0])
    np.testing.assert_allclose(result.singular_values, plain.singular_values, rtol=1e-12)


def test_result_diagnostics_are_consistent() -> None:
    scores, features, _ = simulate_lqr(TRUE_WEIGHTS[3], N_EPISODES, seed=10)
    result = recover(scores, features, GAMMA)
    jac = result.jacobian
    assert jac.shape == (3, 3)
    assert result.gradient_norm == pytest.approx(np.linalg.norm(jac @ result.weights))
    norms = np.linalg.norm(jac, axis=0)
    np.testing.assert_allclose(result.column_norms, norms / norms.max())
    np.testing.assert_allclose(
        result.singular_values, np.linalg.svd(jac / norms, compute_uv=False), rtol=1e-12
    )
    assert result.intervals is None
    # The true weights make the exact gradient vanish: one singular value is near 0.
    assert result.singular_values[-1] < 0.1 * result.singular_values[0]


def test_scale_free_residual_ignores_feature_scales_and_the_smallest_column() -> None:
    """Rescaling a feature rescales its Jacobian column: the raw argmin slides onto the smallest column
    (a near-trivial ω), the scale-free residual and weights do not move."""
    scores, features, _ = simulate_lqr(TRUE_WEIGHTS[3], N_EPISODES, seed=10)
    result = recover(scores, features, GAMMA)
    assert 0.0 <= result.scale_free_residual < 0.1  # the true ω makes the expert near-stationary
    shrunk = features * np.array([1.0, 1.0, 1e-3])
    small = recover(scores, shrunk, GAMMA)
    assert small.weights[2] > 0.9  # ‖Jω‖ is smallest on the shrunk column, whatever the driver prefers
    assert small.scale_free_residual == pytest.approx(result.scale_free_residual, rel=1e-9)
    np.testing.assert_allclose(small.scale_free_weights, result.scale_free_weights, atol=1e-9)
    unit = result.jacobian / np.linalg.norm(result.jacobian, axis=0)
    best = minimize_on_simplex(unit.T @ unit)
    assert result.scale_free_residual == pytest.approx(np.linalg.norm(unit @ best))


def test_scale_free_reward_weights_make_the_same_gradient_as_the_unit_column_solution() -> None:
    """ω ∝ ω̃ / ‖J_i‖: J ω is Ĵ ω̃ up to a positive factor, and the result is on the simplex."""
    scores, features, _ = simulate_lqr(TRUE_WEIGHTS[3], N_EPISODES, seed=10)
    shrunk = recover(scores, features * np.array([1.0, 1.0, 1e-3]), GAMMA)
    weights = reward_weights(shrunk, "scale_free")
    assert weights.sum() == pytest.approx(1.0) and (weights >= 0).all()
    unit = shrunk.jacobian / np.linalg.norm(shrunk.jacobian, axis=0)
    direction = unit @ shrunk.scale_free_weights
    np.testing.assert_allclose(
        shrunk.jacobian @ weights / np.linalg.norm(shrunk.jacobian @ weights),
        direction / np.linalg.norm(direction),
        atol=1e-9,
    )
    assert reward_weights(shrunk, "raw") is shrunk.weights
    with pytest.raises(ValueError, match="objective"):
        reward_weights(shrunk, "best")


def test_bootstrap_intervals_contain_estimate_and_are_reproducible() -> None:
    scores, features, _ = simulate_lqr(TRUE_WEIGHTS[3], N_EPISODES, seed=11)
    first = recover(scores, features, GAMMA, n_bootstrap=100, seed=123)
    again = recover(scores, features, GAMMA, n_bootstrap=100, seed=123)
    other = recover(scores, features, GAMMA, n_bootstrap=100, seed=124)
    assert first.intervals.shape == (3, 2)
    assert np.all(first.intervals[:, 0] <= first.weights)
    assert np.all(first.weights <= first.intervals[:, 1])
    assert np.all(first.intervals[:, 0] < first.intervals[:, 1])
    np.testing.assert_array_equal(first.intervals, again.intervals)
    assert not np.array_equal(first.intervals, other.intervals)
    np.testing.assert_array_equal(first.weights, other.weights)


def _valid_inputs() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(13)
    return rng.normal(size=(4, 5, 2)), rng.normal(size=(4, 5, 3))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"scores": np.ones((3, 5, 2))}, "disagree"),
        ({"scores": np.ones((4, 6, 2))}, "disagree"),
        ({"scores": np.ones((4, 5))}, r"\(N, T, d\)"),
        ({"features": np.ones((4, 5))}, r"\(N, T, q\)"),
        ({"scores": np.full((4, 5, 2), np.nan)}, "scores contain NaN"),
        ({"features": np.full((4, 5, 3), np.inf)}, "features contain NaN"),
        ({"estimator": "natural"}, "unknown estimator"),
        ({"gamma": 0.0}, "gamma"),
        ({"gamma": 1.5}, "gamma"),
        ({"gamma": float("nan")}, "gamma"),
        ({"mask": np.ones((4, 4))}, "mask must have shape"),
        ({"mask": np.full((4, 5), 0.5)}, "0 or 1"),
        ({"n_bootstrap": -1}, "n_bootstrap"),
        ({"features": np.zeros((4, 5, 3))}, "every Jacobian column is zero"),
    ],
)
def test_invalid_inputs_raise(change: dict, message: str) -> None:
    scores, features = _valid_inputs()
    arguments = {"scores": scores, "features": features, "gamma": 0.9} | change
    with pytest.raises(ValueError, match=message):
        recover(**arguments)


def test_nan_in_an_unmasked_step_raises_but_masked_nan_does_not() -> None:
    scores, features = _valid_inputs()
    features[0, -1, 0] = np.nan
    mask = np.ones((4, 5))
    with pytest.raises(ValueError, match="features contain NaN"):
        jacobian(scores, features, 0.9, mask=mask)
    mask[0, -1] = 0
    assert np.all(np.isfinite(jacobian(scores, features, 0.9, mask=mask)))
