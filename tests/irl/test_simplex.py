"""Tests of irl.simplex: min ωᵀPω over the probability simplex, against a brute-force grid."""

from __future__ import annotations

import numpy as np
import pytest

from irl.simplex import (
    ENUMERATION_LIMIT,
    _minimize_by_enumeration,
    _minimize_by_projected_gradient,
    minimize_on_simplex,
)

GRID_STEPS = {2: 20_000, 3: 400}


def simplex_grid(q: int) -> np.ndarray:
    """All points of the simplex in R^q with coordinates on a 1/steps lattice, (m, q)."""
    steps = GRID_STEPS[q]
    if q == 2:
        w0 = np.arange(steps + 1) / steps
        return np.column_stack([w0, 1.0 - w0])
    i, j = np.meshgrid(np.arange(steps + 1), np.arange(steps + 1), indexing="ij")
    keep = i + j <= steps
    w0, w1 = i[keep] / steps, j[keep] / steps
    return np.column_stack([w0, w1, 1.0 - w0 - w1])


def objective(P: np.ndarray, w: np.ndarray) -> np.ndarray:
    """ωᵀPω for one (q,) or many (m, q) points."""
    return np.einsum("...i,ij,...j->...", w, P, w)


def tangent_curvature(P: np.ndarray) -> float:
    """Smallest eigenvalue of P restricted to the tangent space {v : Σ v = 0} of the simplex."""
    q = P.shape[0]
    basis = np.linalg.qr(np.eye(q) - 1.0 / q)[0][:, : q - 1]
    return float(np.linalg.eigvalsh(basis.T @ P @ basis)[0])


def assert_on_simplex(w: np.ndarray) -> None:
    assert np.all(w >= 0.0)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)


def assert_matches_grid(P: np.ndarray) -> np.ndarray:
    """The solver is at least as good as every grid point, and close to the grid's argmin.

    Closeness uses a computed bound: at the constrained minimum ω*, f(ω) − f(ω*) ≥ λ‖ω − ω*‖² for
    every feasible ω, with λ the tangent curvature, so the grid's best point lies within
    sqrt((f_grid − f*)/λ) of ω*.
    """
    w = minimize_on_simplex(P)
    assert_on_simplex(w)
    grid = simplex_grid(P.shape[0])
    values = objective(P, grid)
    best = int(np.argmin(values))
    f_star = objective(P, w)
    scale = np.trace(P)
    assert f_star <= values[best] + 1e-12 * scale
    curvature = tangent_curvature(P)
    if curvature > 1e-9 * scale:
        radius = np.sqrt(max(values[best] - f_star, 0.0) / curvature)
        assert np.linalg.norm(grid[best] - w) <= radius + 1e-9
    return w


def random_psd(rng: np.random.Generator, q: int, rank: int) -> np.ndarray:
    """A random (q, q) PSD matrix of the given rank."""
    a = rng.normal(size=(rank, q))
    return a.T @ a


@pytest.mark.parametrize("q", [2, 3])
@pytest.mark.parametrize("seed", range(5))
def test_random_full_rank_matches_grid(q: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    assert_matches_grid(random_psd(rng, q, q))


@pytest.mark.parametrize("q", [2, 3])
@pytest.mark.parametrize("seed", range(5))
def test_rank_deficient_matches_grid(q: int, seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    for rank in range(1, q):
        assert_matches_grid(random_psd(rng, q, rank))


@pytest.mark.parametrize("q", [2, 3])
@pytest.mark.parametrize("seed", range(5))
def test_badly_scaled_matches_grid(q: int, seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    assert_matches_grid(1e8 * random_psd(rng, q, q))
    column_scales = np.diag(10.0 ** rng.uniform(-2.0, 4.0, size=q))
    assert_matches_grid(column_scales @ random_psd(rng, q, q) @ column_scales)


def test_minimum_at_a_vertex() -> None:
    # Columns a0 = (1, 0), a1 = (2, 1), a2 = (2, −1): a0ᵀa_j ≥ a0ᵀa0, so e0 satisfies the KKT
    # conditions.
    a = np.array([[1.0, 2.0, 2.0], [0.0, 1.0, -1.0]])
    w = assert_matches_grid(1e8 * (a.T @ a))
    np.testing.assert_array_equal(w, [1.0, 0.0, 0.0])


def test_minimum_on_an_edge() -> None:
    # On the edge a0 = (1, 0), a1 = (−1, 1) the minimum is at t = 2/5; a2 = (3, 3) points away.
    a = np.array([[1.0, -1.0, 3.0], [0.0, 1.0, 3.0]])
    w = assert_matches_grid(a.T @ a)
    assert w[2] == 0.0
    np.testing.assert_allclose(w, [0.6, 0.4, 0.0], atol=1e-12)


def test_zero_objective_on_a_flat_face_is_found_and_deterministic() -> None:
    # Rank 1 with the null space meeting the simplex in a segment: the minimum value is 0.
    a = np.array([[1.0, 1.0, -2.0]])
    P = 1e8 * (a.T @ a)
    w = minimize_on_simplex(P)
    assert_on_simplex(w)
    assert objective(P, w) <= 1e-12 * np.trace(P)
    np.testing.assert_array_equal(w, minimize_on_simplex(P))


def test_zero_matrix_gives_first_vertex() -> None:
    np.testing.assert_array_equal(minimize_on_simplex(np.zeros((3, 3))), [1.0, 0.0, 0.0])


def test_single_feature() -> None:
    np.testing.assert_array_equal(minimize_on_simplex(np.array([[4.0]])), [1.0])


@pytest.mark.parametrize("seed", range(3))
def test_projected_gradient_agrees_with_enumeration(seed: int) -> None:
    # Rank 3 of 8: the minimiser need not be unique, so only the values are compared; full rank:
    # the minimiser is unique and the points must agree too.
    rng = np.random.default_rng(300 + seed)
    for rank in (3, 8):
        P = random_psd(rng, 8, rank)
        P = P / np.trace(P)
        exact = _minimize_by_enumeration(P)
        approximate = _minimize_by_projected_gradient(P)
        assert objective(P, approximate) <= objective(P, exact) + 1e-12
        if rank == 8:
            np.testing.assert_allclose(approximate, exact, atol=1e-6)


def test_large_problem_satisfies_kkt() -> None:
    q = ENUMERATION_LIMIT + 3
    rng = np.random.default_rng(400)
    P = 1e6 * random_psd(rng, q, q)
    w = minimize_on_simplex(P)
    assert_on_simplex(w)
    gradient = 2.0 * P @ w / np.trace(P)
    support = w > 1e-9
    multiplier = gradient[support].mean()
    np.testing.assert_allclose(gradient[support], multiplier, atol=1e-8)
    assert np.all(gradient[~support] >= multiplier - 1e-8)


@pytest.mark.parametrize(
    "P",
    [
        np.zeros((2, 3)),
        np.zeros((0, 0)),
        np.array([[1.0, np.nan], [np.nan, 1.0]]),
        np.ones(3),
        np.array([[1.0, 2.0], [2.0, 1.0]]),
        -np.eye(2),
    ],
)
def test_invalid_matrix_raises(P: np.ndarray) -> None:
    with pytest.raises(ValueError):
        minimize_on_simplex(P)
