"""Multi-intent GIRL without labels: Σ-GIRL's multiple-intention EM with the drivers as units.

Ramponi, Likmeta, Metelli, Tirinzoni & Restelli, "Truly Batch Model-Free Inverse Reinforcement Learning
about Multiple Intentions" (AISTATS 2020). Each driver i has an expert θ_i and a GIRL Jacobian Ĵ_i
(d × q), the mean of its N_i episodes' terms (`irl.girl.episode_terms`), so Ĵ_i is asymptotically
Gaussian about the true Jacobian ∇_i. An expert optimal for ω has ∇_i ω = 0, and Σ-GIRL scores ω by the
likelihood of Ĵ_i under the closest such ∇_i; for a Gaussian with covariance Σ_i its negative log is,
up to a constant free of ω,

    L_i(ω) = ĝ_i(ω)ᵀ Σ_i(ω)⁻¹ ĝ_i(ω),    ĝ_i(ω) = Ĵ_i ω,   Σ_i(ω) = Cov(Ĵ_i ω)

(the Mahalanobis distance of the gradient of r_ω from 0). It does not change with the scale of ω,
so it cannot slide onto a small column as ‖Ĵ ω‖² can. Departure (docs/departures.md): Σ_i(ω) is taken
diagonal, Σ_i(ω)_kk = ωᵀ C_ik ω with C_ik the (q, q) covariance of row k of the mean; a driver's ~10
episodes cannot estimate the full covariance (rank ≤ N_i − 1 < d), and on 100 rollouts, where it can,
the full one separates the styles far worse (bench/multi_intent_ceiling.md).

The mixture: driver i has intention k with prior α_k, and p(Ĵ_i | k) ∝ exp(−½ L_i(ω_k)). EM:

    E-step: z_ik = α_k exp(−½ L_i(ω_k)) / Σ_l α_l exp(−½ L_i(ω_l))
    M-step: α_k = mean_i z_ik,  ω_k = argmin_{ω ∈ Δ} Σ_i z_ik L_i(ω)

L_i is a ratio of quadratics, not convex: the M-step searches a grid on the simplex (L of every driver
at every grid point is computed once, so each M-step is one matrix product) and polishes the best grid
point by SLSQP. K is given, or chosen by BIC over K = 1..K_max with the drivers as the n of the
penalty: BIC = −2 ℓ + (K q − 1) log n, ℓ = Σ_i log Σ_k α_k exp(−½ L_i(ω_k)).
Before the EM every L_i is divided by the set's over-dispersion φ ≥ 1 (`dispersion`: a driver's
statistic at its own best ω against the χ² it would follow under an exact Gaussian model), a
quasi-likelihood; φ = 1 when the model holds (the LQR of the tests).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from itertools import combinations

import numpy as np
import scipy.optimize
from scipy.special import logsumexp

GRID_POINTS = 6000
"""About how many simplex points the M-step's grid holds (the resolution follows from q)."""

EM_ITERATIONS = 200
EM_TOLERANCE = 1e-6
"""EM stops when ℓ rises by less than this fraction of |ℓ| (or after `EM_ITERATIONS`)."""
RESTARTS = 8
"""EM starts per K: each from K distinct drivers' own best ω; the highest likelihood is kept."""

RULE_SCALES = (1e-2, 1e4)
"""The range of ρ, the style weights' scale against the rules' fixed weights (`rule_grid`): the
intentions' measured comfort weight runs 5–68 times the stop term's (bench/multi_intent_rules.md)."""

MEMBER_FLOOR = 1e-9
"""Responsibility below which a driver is left out of a bootstrap objective (`bootstrap_weights`)."""

_VARIANCE_FLOOR = 1e-12
"""Relative floor on a row's variance ωᵀ C ω (a parameter whose score is always 0 has none)."""


@dataclass(frozen=True, eq=False)
class DriverGradient:
    """One driver's GIRL estimate: jacobian (d, q) the mean of its episodes' terms, covariance
    (d, q, q) the covariance of each row of that mean (row k's C_k = Cov_n(term_n[k]) / N), and
    its number of episodes N."""

    jacobian: np.ndarray
    covariance: np.ndarray
    episodes: int


def driver_gradient(terms: np.ndarray) -> DriverGradient:
    """The mean and its row covariances from one driver's per-episode terms (N, d, q), N ≥ 2."""
    terms = np.asarray(terms, dtype=float)
    n = terms.shape[0]
    if terms.ndim != 3 or n < 2:
        raise ValueError(f"a driver needs the terms (N, d, q) of 2 or more episodes, got {terms.shape}")
    centred = terms - terms.mean(axis=0)
    covariance = np.einsum("ndi,ndj->dij", centred, centred) / (n - 1) / n
    return DriverGradient(terms.mean(axis=0), covariance, n)


def statistic(drivers: list[DriverGradient], omegas: np.ndarray) -> np.ndarray:
    """L_i(ω) (n_drivers, M) of each driver at each of M weight vectors omegas (M, q) (module doc)."""
    jacobians = np.stack([driver.jacobian for driver in drivers])  # (n, d, q)
    covariances = np.stack([driver.covariance for driver in drivers])  # (n, d, q, q)
    n, d, q = jacobians.shape
    outer = (omegas[:, :, None] * omegas[:, None, :]).reshape(len(omegas), q * q)  # (M, q²)
    gradient = (jacobians.reshape(n * d, q) @ omegas.T).reshape(n, d, -1)  # (n, d, M)
    variance = (covariances.reshape(n * d, q * q) @ outer.T).reshape(n, d, -1)
    floor = _VARIANCE_FLOOR * np.maximum(np.abs(covariances).max(axis=(1, 2, 3)), 1e-300)
    return np.sum(gradient**2 / np.maximum(variance, floor[:, None, None]), axis=1)


def simplex_grid(q: int, points: int = GRID_POINTS) -> np.ndarray:
    """(M, q) every ω on the simplex with coordinates in steps of 1/r, r the largest with M ≤ points."""
    resolution = 1
    while _count(q, resolution + 1) <= points:
        resolution += 1
    rows = []
    for bars in combinations(range(resolution + q - 1), q - 1):
        edges = np.array((-1, *bars, resolution + q - 1))
        rows.append(np.diff(edges) - 1)
    return np.array(rows, dtype=float) / resolution


def rule_grid(q: int, rules: dict[int, float], points: int = GRID_POINTS) -> np.ndarray:
    """(M, q) the ω of the split between rules and style, each row normalised to sum 1: the rule
    columns at their fixed weights w_r (`rules`, {column: weight > 0}), the style columns ρ u with u
    on the style simplex (`simplex_grid`) and ρ ∈ {0} ∪ `RULE_SCALES` (log-spaced). L_i does not
    change with the scale of ω, so the rules' weights set it and the style weights are free ≥ 0
    (the multi-intent form of `irl.girl.recover_split`,
    docs/reward.md#the-split-between-rules-and-style)."""
    style = [c for c in range(q) if c not in rules]
    scales_count = points if len(style) == 1 else int(np.sqrt(points))
    directions = simplex_grid(len(style), points // scales_count) if len(style) > 1 else np.ones((1, 1))
    scales = np.geomspace(*RULE_SCALES, scales_count)  # (R,)
    rows = np.zeros((1 + len(scales) * len(directions), q))  # row 0: the rules alone (ρ = 0), once
    rows[1:, style] = (scales[:, None, None] * directions[None]).reshape(-1, len(style))
    for column, weight in rules.items():
        rows[:, column] = weight
    return rows / rows.sum(axis=1, keepdims=True)


def _count(q: int, resolution: int) -> int:
    """Number of grid points of `simplex_grid` at a resolution: C(r + q − 1, q − 1)."""
    from math import comb

    return comb(resolution + q - 1, q - 1)


@dataclass(frozen=True, eq=False)
class Mixture:
    """One EM fit: weights (K, q) ω_k, priors (K,) α_k, responsibilities (n, K) z_ik, log_likelihood ℓ,
    bic, iterations run, and the over-dispersion φ its statistics were divided by (`dispersion`)."""

    weights: np.ndarray
    priors: np.ndarray
    responsibilities: np.ndarray
    log_likelihood: float
    bic: float
    iterations: int
    dispersion: float = 1.0


def em(drivers: list[DriverGradient], k: int, grid: np.ndarray, seed: int = 0) -> Mixture:
    """The best of `RESTARTS` EM runs with K = k intentions (module docstring), polished by SLSQP.

    Raises:
        ValueError: if k is not in 1..(number of drivers).
    """
    if not 1 <= k <= len(drivers):
        raise ValueError(f"K = {k} intentions needs 1 ≤ K ≤ {len(drivers)} (the number of drivers)")
    table = statistic(drivers, grid)  # (n, M)
    indices, priors, _, iterations = grid_em(table, k, seed)
    responsibilities = posterior(table, indices, priors)
    weights = np.array([polish(drivers, grid[j], responsibilities[:, c])
                        for c, j in enumerate(indices)])  # fmt: skip
    return mixture(drivers, weights, priors, iterations)


def grid_em(table: np.ndarray, k: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, float, int]:
    """The best of `RESTARTS` EM runs on a table (n, M) of L_i at M grid points, each ω_k a grid point:
    (grid index of each ω_k (K,), α (K,), ℓ, iterations). The first start is `_spread`, the others
    K random drivers' own best points."""
    rng = np.random.default_rng(seed)
    own_best = table.argmin(axis=1)
    best = None
    for restart in range(RESTARTS if k > 1 else 1):
        starts = rng.choice(len(table), size=k, replace=False) if restart else _spread(table, k)
        fit = _em_on_grid(table, own_best[starts])
        if best is None or fit[2] > best[2]:
            best = fit
    return best


def _spread(table: np.ndarray, k: int) -> np.ndarray:
    """K drivers far apart (farthest point by the statistic at each one's best ω): a fixed start."""
    own = table[:, table.argmin(axis=1)]  # own[i, j]: driver i at driver j's best ω
    chosen = [int(np.argmin(table.min(axis=1)))]
    while len(chosen) < k:
        distance = np.min(own[:, chosen] + own[chosen, :].T, axis=1)
        distance[chosen] = -np.inf
        chosen.append(int(np.argmax(distance)))
    return np.array(chosen)


def _em_on_grid(table: np.ndarray, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, int]:
    """EM with each ω_k restricted to the grid: (grid index of each ω_k (K,), α (K,), ℓ, iterations)."""
    k = len(indices)
    priors = np.full(k, 1.0 / k)
    previous = -np.inf
    iteration = 0
    while iteration < EM_ITERATIONS:
        iteration += 1
        z = posterior(table, indices, priors)
        priors = np.maximum(z.mean(axis=0), 1e-12)
        indices = np.argmin(z.T @ table, axis=1)
        current = _log_likelihood(table[:, indices], priors)
        if current - previous <= EM_TOLERANCE * max(1.0, abs(current)):
            break
        previous = current
    return indices, priors, current, iteration


def posterior(table: np.ndarray, indices: np.ndarray, priors: np.ndarray) -> np.ndarray:
    """Responsibilities z (n, K) from L at each ω_k's grid point (the E-step)."""
    logits = np.log(priors)[None, :] - 0.5 * table[:, indices]
    return np.exp(logits - logsumexp(logits, axis=1, keepdims=True))


def _log_likelihood(statistics: np.ndarray, priors: np.ndarray) -> float:
    """ℓ = Σ_i log Σ_k α_k exp(−½ L_i(ω_k)), statistics (n, K)."""
    return float(np.sum(logsumexp(np.log(priors)[None, :] - 0.5 * statistics, axis=1)))


def polish(drivers: list[DriverGradient], start: np.ndarray, responsibility: np.ndarray) -> np.ndarray:
    """argmin over the simplex of Σ_i z_i L_i(ω) by SLSQP from a grid point (q,); the grid point is kept
    when SLSQP does not improve on it."""

    def objective(omega: np.ndarray) -> float:
        return float(responsibility @ statistic(drivers, omega[None, :])[:, 0])

    found = scipy.optimize.minimize(
        objective, start, method="SLSQP", bounds=[(0.0, 1.0)] * len(start),
        constraints=[{"type": "eq", "fun": lambda w: np.sum(w) - 1.0}], options={"ftol": 1e-12},
    )  # fmt: skip
    candidate = np.clip(found.x, 0.0, None)
    candidate = candidate / candidate.sum()
    return candidate if objective(candidate) < objective(start) else start


def mixture(
    drivers: list[DriverGradient], weights: np.ndarray, priors: np.ndarray, iterations: int = 0
) -> Mixture:
    """The `Mixture` at given ω (K, q) and α (K,): one E-step for the responsibilities, ℓ and BIC."""
    statistics = statistic(drivers, weights)
    responsibilities = posterior(statistics, np.arange(len(priors)), priors)
    log_likelihood = _log_likelihood(statistics, priors)
    k, q = weights.shape
    bic = -2.0 * log_likelihood + (k * q - 1) * np.log(len(drivers))
    return Mixture(weights, priors, responsibilities, log_likelihood, float(bic), iterations)


def select(
    drivers: list[DriverGradient], k_max: int, k: int | None = None, seed: int = 0
) -> tuple[Mixture, dict[int, float]]:
    """The mixture with K given, or with the lowest BIC over K = 1..k_max; and each K's BIC tried.

    The statistics are first divided by the set's over-dispersion φ (`dispersion`), the fit's
    `dispersion`."""
    grid = simplex_grid(drivers[0].jacobian.shape[1])
    phi = dispersion(drivers, grid)
    drivers = scaled(drivers, phi)
    candidates = [k] if k is not None else range(1, min(k_max, len(drivers)) + 1)
    fits = {c: em(drivers, c, grid, seed) for c in candidates}
    chosen = min(fits, key=lambda c: fits[c].bic)
    return replace(fits[chosen], dispersion=phi), {c: fit.bic for c, fit in fits.items()}


def dispersion(drivers: list[DriverGradient], grid: np.ndarray) -> float:
    """φ = max(1, mean_i min_ω L_i(ω) / (d − q + 1)): how much larger each driver's statistic at its
    own best ω is than the χ²_{d−q+1} a correct Gaussian model gives (a quasi-likelihood's dispersion).

    Departure (docs/departures.md): Σ-GIRL takes the Gaussian model as exact. Our drivers' experts
    are fits from ~10 episodes and SUMO's driver is not a linear-Gaussian policy, so L_i at the
    driver's own optimum is φ ≈ 2–6 times the χ² mean; unscaled, every split of the drivers looks
    significant and BIC takes the largest K."""
    d, q = drivers[0].jacobian.shape
    own = statistic(drivers, grid).min(axis=1)
    return max(1.0, float(np.mean(own)) / max(d - q + 1, 1))


def scaled(drivers: list[DriverGradient], phi: float) -> list[DriverGradient]:
    """The drivers with their covariances times φ: every L_i divided by φ."""
    return [replace(driver, covariance=driver.covariance * phi) for driver in drivers]


def bootstrap_weights(
    terms: list[np.ndarray], fit: Mixture, resamples: int, seed: int = 0,
    grid: np.ndarray | None = None,
) -> np.ndarray:  # fmt: skip
    """5 %–95 % intervals (K, q, 2) of each ω_k: every driver's episodes resampled with replacement,
    the responsibilities held at the fit's, and each ω_k re-solved on the grid (`simplex_grid`: steps
    of 1/108 for q = 3, or the fit's own, e.g. `rule_grid`; not polished, which would cost ~0.06 s
    per intention and resample).

    terms: each driver's per-episode terms (N_i, d, q), in the order of the fit's drivers.

    Every driver's episodes are drawn (the same random stream whatever the fit), but L_i is computed
    only for the drivers whose largest responsibility exceeds `MEMBER_FLOOR` (the others' share of
    every objective is below it): one intention's intervals cost its members, not all n drivers.
    """
    rng = np.random.default_rng(seed)
    grid = simplex_grid(terms[0].shape[2]) if grid is None else grid
    kept = fit.responsibilities.max(axis=1) > MEMBER_FLOOR  # (n,)
    samples = np.empty((resamples, *fit.weights.shape))
    for r in range(resamples):
        draws = [rng.integers(0, len(t), size=len(t)) for t in terms]
        drawn = [driver_gradient(t[i]) for t, i, keep in zip(terms, draws, kept, strict=True) if keep]
        drivers = scaled(drawn, fit.dispersion)
        objective = fit.responsibilities[kept].T @ statistic(drivers, grid)  # (K, M)
        samples[r] = grid[np.argmin(objective, axis=1)]
    return np.percentile(samples, [5.0, 95.0], axis=0).transpose(1, 2, 0)
