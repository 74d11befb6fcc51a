"""The linear-quadratic regulator of Pirotta & Restelli (2016) that the GIRL tests recover rewards on:
its costs, the optimal gains for a reward weighting, and sampled episodes."""

from __future__ import annotations

import numpy as np

GAMMA = 0.9
HORIZON = 50
X0 = 10.0
NOISE_VARIANCE = 0.1
N_EPISODES = 1000
TRUE_WEIGHTS = {2: np.array([0.3, 0.7]), 3: np.array([0.2, 0.3, 0.5])}


def cost_matrices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Diagonals of Q_i and R_i as rows (n, n): Q_i is 0.9 at i, 0.1 elsewhere; R_i the reverse."""
    eye = np.eye(n)
    return 0.1 + 0.8 * eye, 0.9 - 0.8 * eye


def optimal_gains(omega: np.ndarray) -> np.ndarray:
    """θ_j = −k_j, the optimal discounted LQR gains of x' = x + u with Q = Σ ω_i Q_i, R = Σ ω_i R_i.

    Per dimension the discounted Riccati equation p = q + γ p r / (r + γ p) is iterated to its fixed
    point; the gain is k = γ p / (r + γ p).
    """
    q_diag, r_diag = cost_matrices(omega.size)
    q, r = omega @ q_diag, omega @ r_diag
    p = q.copy()
    for _ in range(2000):
        p = q + GAMMA * p * r / (r + GAMMA * p)
    return -GAMMA * p / (r + GAMMA * p)


def simulate_lqr(
    omega: np.ndarray, n_episodes: int, seed: int, x0: np.ndarray | float = X0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Episodes of the noisy optimal expert u_j ~ N(θ_j x_j, 0.1) from x₀ = 10·1 (or x0 (N,) each).

    Returns:
        scores (N, T, n) = (u − θx) x / 0.1, features (N, T, n) ϕ_i = −(xᵀQ_i x + uᵀR_i u), and θ.
    """
    n = omega.size
    theta = optimal_gains(omega)
    q_diag, r_diag = cost_matrices(n)
    rng = np.random.default_rng(seed)
    x = np.ones((n_episodes, n)) * np.reshape(x0, (-1, 1))
    scores = np.empty((n_episodes, HORIZON, n))
    features = np.empty((n_episodes, HORIZON, n))
    for t in range(HORIZON):
        noise = rng.normal(scale=np.sqrt(NOISE_VARIANCE), size=x.shape)
        u = theta * x + noise
        scores[:, t] = noise * x / NOISE_VARIANCE
        features[:, t] = -((x**2) @ q_diag.T + (u**2) @ r_diag.T)
        x = x + u
    return scores, features, theta
