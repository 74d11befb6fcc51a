"""Per-step scores of the MLP-Gaussian policy over every parameter of its network, by `torch.func`.

With pedal ~ N(μ_θ(x), σ²) and σ held fixed, ∇θ log π(a | s) = (a − μ_θ(x)) ∇θ μ_θ(x) / σ². The
per-sample gradient ∇θ μ_θ(x) of each row is `torch.func.vmap` over `torch.func.grad` of the network's
output for one input. θ is every layer's weight (row-major) and bias in order, so the last layer's
(w, b) are the final h_last + 1 entries: those entries are `MLPGaussianPolicy.scores`'.
"""

from __future__ import annotations

import numpy as np

Layers = list[tuple[np.ndarray, np.ndarray]]


def flat_parameters(layers: Layers) -> np.ndarray:
    """(P,) every layer's weight (out, in) flattened row-major, then its bias (out,), layer by layer."""
    return np.concatenate([np.concatenate([w.ravel(), b]) for w, b in layers])


def unflatten(layers: Layers, vector: np.ndarray) -> Layers:
    """`layers`' shapes filled from `vector` (P,), the inverse of `flat_parameters`."""
    vector = np.asarray(vector, dtype=np.float64)
    if vector.shape != (sum(w.size + b.size for w, b in layers),):
        raise ValueError(f"parameter vector of shape {vector.shape} does not fit the layers")
    out, start = [], 0
    for w, b in layers:
        weight = vector[start : start + w.size].reshape(w.shape).copy()
        start += w.size
        out.append((weight, vector[start : start + b.size].copy()))
        start += b.size
    return out


def full_scores(layers: Layers, x: np.ndarray, actions: np.ndarray, sigma: float) -> np.ndarray:
    """∇θ log N(a | μ_θ(x), σ²) (n, P) of each row, θ all of `flat_parameters(layers)`.

    Args:
        layers: the network's (weight, bias) pairs; ReLU hidden layers, a linear output of width 1.
        x: (n, k) network inputs.
        actions: (n,) pedals.
        sigma: the fixed standard deviation, > 0.
    """
    import torch
    from torch.func import grad, vmap

    if sigma <= 0.0:
        raise ValueError(f"sigma must be positive, got {sigma}")
    params = tuple(torch.from_numpy(np.ascontiguousarray(a)) for pair in layers for a in pair)
    inputs = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float64))

    def mean(parameters: tuple, row):
        h = row
        for k in range(0, len(parameters) - 2, 2):
            h = torch.relu(parameters[k] @ h + parameters[k + 1])
        return parameters[-2][0] @ h + parameters[-1][0]

    with torch.no_grad():
        means = vmap(mean, in_dims=(None, 0))(params, inputs)
    gradients = vmap(grad(mean), in_dims=(None, 0))(params, inputs)
    flat = torch.cat([g.reshape(len(inputs), -1) for g in gradients], dim=1).numpy()
    residual = (np.asarray(actions, dtype=np.float64) - means.numpy()) / sigma**2
    return residual[:, None] * flat
