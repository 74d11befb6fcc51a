"""Tests of irl.multi_intent (Σ-GIRL's multiple-intention EM) on what is known: a two-intent LQR whose
optimal gains are computed from the Riccati equation, and synthetic Jacobians with known null vectors;
and of irl.girl.episode_terms and irl.cluster_agreement."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from irl.cluster_agreement import adjusted_rand_index
from irl.girl import episode_terms, jacobian
from irl.multi_intent import (
    MEMBER_FLOOR,
    bootstrap_weights,
    driver_gradient,
    em,
    rule_grid,
    select,
    simplex_grid,
    statistic,
)
from tests.irl.lqr import GAMMA, simulate_lqr

LQR_INTENTIONS = (np.array([0.3, 0.7]), np.array([0.8, 0.2]))


@pytest.mark.parametrize("estimator", ["gpomdp", "reinforce"])
def test_episode_terms_average_to_the_jacobian(estimator):
    scores, features, _ = simulate_lqr(np.array([0.3, 0.7]), 60, seed=1)
    mask = np.ones(scores.shape[:2])
    mask[::3, 40:] = 0.0  # some episodes end early
    groups = np.arange(60) % 3
    terms = episode_terms(scores, features, GAMMA, mask, estimator, groups=groups)
    expected = jacobian(scores, features, GAMMA, mask, estimator, groups=groups)
    assert terms.shape == (60, 2, 2)
    np.testing.assert_allclose(terms.mean(axis=0), expected, rtol=1e-10, atol=1e-10)


def lqr_agents(n_agents: int, episodes: int) -> tuple[list[np.ndarray], np.ndarray]:
    """Per-episode GIRL terms of agents alternating between the two LQR intentions, and the truth."""
    truth = np.arange(n_agents) % 2
    terms = [
        episode_terms(*simulate_lqr(LQR_INTENTIONS[k], episodes, seed=100 + a)[:2], GAMMA)
        for a, k in enumerate(truth)
    ]
    return terms, truth


def test_two_intent_lqr_recovers_each_intention_within_0_05():
    terms, truth = lqr_agents(10, 30)
    fit, bics = select([driver_gradient(t) for t in terms], k_max=4)
    assert len(fit.weights) == 2, bics
    found = fit.responsibilities.argmax(axis=1)
    assert adjusted_rand_index(found, truth) == 1.0
    for k in range(2):
        true = LQR_INTENTIONS[truth[found == k][0]]
        assert np.linalg.norm(fit.weights[k] - true) < 0.05, (fit.weights, k)
    intervals = bootstrap_weights(terms, fit, resamples=20, seed=0)
    assert intervals.shape == (2, 2, 2)
    step = 1.0 / (len(simplex_grid(2)) - 1)  # the bootstrap's ω lie on the grid
    assert np.all(intervals[..., 0] <= fit.weights + step)
    assert np.all(fit.weights <= intervals[..., 1] + step)


def test_bootstrap_leaves_out_drivers_outside_the_intention():
    """One intention's intervals (`bootstrap_weights` on its column) read only its members' terms: a
    driver of responsibility 0 (below `MEMBER_FLOOR`) may have NaN terms and change nothing."""
    terms, truth = lqr_agents(6, 30)
    fit, _ = select([driver_gradient(t) for t in terms], k_max=2, k=2)
    members = truth == 0
    one = replace(fit, weights=fit.weights[:1], priors=fit.priors[:1],
                  responsibilities=members[:, None].astype(float))  # fmt: skip
    spoiled = [t if m else np.full_like(t, np.nan) for t, m in zip(terms, members, strict=True)]
    kept = bootstrap_weights(spoiled, one, 10)
    assert np.all(np.isfinite(kept)) and MEMBER_FLOOR > 0.0
    np.testing.assert_array_equal(kept, bootstrap_weights(terms, one, 10))


def test_one_intent_lqr_keeps_one_intention():
    terms = [
        episode_terms(*simulate_lqr(LQR_INTENTIONS[0], 30, seed=200 + a)[:2], GAMMA) for a in range(8)
    ]
    fit, bics = select([driver_gradient(t) for t in terms], k_max=3)
    assert len(fit.weights) == 1, bics
    assert np.linalg.norm(fit.weights[0] - LQR_INTENTIONS[0]) < 0.05


def synthetic_terms(omega: np.ndarray, rng: np.random.Generator, episodes: int = 10) -> np.ndarray:
    """Episode terms (N, 6, 3) of a driver whose true Jacobian has ω as its null vector, plus noise."""
    base = rng.normal(size=(6, 3))
    true = base - np.outer(base @ omega, omega) / (omega @ omega)  # J ω = 0
    return true + 0.05 * rng.normal(size=(episodes, 6, 3))


def test_three_synthetic_intentions_found_with_k_not_given():
    rng = np.random.default_rng(0)
    intentions = np.array([[0.6, 0.1, 0.3], [0.1, 0.8, 0.1], [0.2, 0.2, 0.6]])
    truth = np.repeat(np.arange(3), 6)
    terms = [synthetic_terms(intentions[k], rng) for k in truth]
    fit, bics = select([driver_gradient(t) for t in terms], k_max=5)
    assert len(fit.weights) == 3, bics
    found = fit.responsibilities.argmax(axis=1)
    assert adjusted_rand_index(found, truth) == 1.0
    for k in range(3):
        assert np.linalg.norm(fit.weights[k] - intentions[truth[found == k][0]]) < 0.05


def test_statistic_is_free_of_the_scale_of_omega():
    rng = np.random.default_rng(1)
    driver = driver_gradient(synthetic_terms(np.array([0.2, 0.3, 0.5]), rng))
    omega = np.array([[0.5, 0.25, 0.25]])
    np.testing.assert_allclose(statistic([driver], 7.0 * omega), statistic([driver], omega))
    assert statistic([driver], np.array([[0.2, 0.3, 0.5]]))[0, 0] < statistic([driver], omega)[0, 0]


def test_simplex_grid_is_on_the_simplex():
    grid = simplex_grid(3, points=100)
    assert len(grid) <= 100 and len(grid) == len(np.unique(grid, axis=0))
    np.testing.assert_allclose(grid.sum(axis=1), 1.0)
    assert grid.min() >= 0.0
    assert {tuple(row) for row in np.eye(3)} <= {tuple(row) for row in grid}


def test_rule_grid_holds_the_rules_and_recovers_a_known_style_weight():
    """`rule_grid`: every row on the simplex with the rule columns in their fixed ratio (1 : 2) and the
    style column free from 0; drivers whose Jacobian's null vector is (1, 3, 2) give back the style
    weight 3 (to the grid's log step) at the argmin of Σ_i L_i, with 2 style columns as well."""
    grid = rule_grid(3, {0: 1.0, 2: 2.0}, points=2000)
    np.testing.assert_allclose(grid.sum(axis=1), 1.0)
    np.testing.assert_allclose(grid[:, 2], 2.0 * grid[:, 0])
    assert grid[:, 1].min() == 0.0 and grid.min() >= 0.0
    rng = np.random.default_rng(3)
    drivers = [driver_gradient(synthetic_terms(np.array([1.0, 3.0, 2.0]), rng, 30)) for _ in range(5)]
    best = grid[np.argmin(statistic(drivers, grid).sum(axis=0))]
    assert best[1] / best[0] == pytest.approx(3.0, rel=0.02)
    two = rule_grid(3, {0: 1.0}, points=3000)
    best = two[np.argmin(statistic(drivers, two).sum(axis=0))]
    np.testing.assert_allclose(best[1:] / best[0], [3.0, 2.0], rtol=0.1)


def test_refusals():
    rng = np.random.default_rng(2)
    drivers = [driver_gradient(synthetic_terms(np.array([0.2, 0.3, 0.5]), rng)) for _ in range(2)]
    with pytest.raises(ValueError, match="1 ≤ K ≤ 2"):
        em(drivers, 3, simplex_grid(3))
    with pytest.raises(ValueError, match="2 or more episodes"):
        driver_gradient(np.zeros((1, 6, 3)))


def test_adjusted_rand_index_by_hand():
    assert adjusted_rand_index([0, 0, 1, 1], ["b", "b", "a", "a"]) == 1.0
    # table [[2, 1, 0], [0, 1, 2]]: Σ C(n_ij, 2) = 2, rows 3 + 3 = 6, columns 1 + 1 + 1 = 3,
    # C(6, 2) = 15: E = 6 · 3 / 15 = 1.2, ARI = (2 − 1.2) / (4.5 − 1.2) = 0.8 / 3.3
    assert adjusted_rand_index([0, 0, 0, 1, 1, 1], [0, 0, 1, 1, 2, 2]) == pytest.approx(0.8 / 3.3)
    with pytest.raises(ValueError):
        adjusted_rand_index([0], [0])
