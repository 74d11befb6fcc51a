"""A small MLP's forward pass in numpy, for acting: ReLU hidden layers, then tanh (`squash`) or nothing.

Rollout workers act with it one state a step (the DDPG actor, `agent.actor`, and the MLP expert,
`irl.mlp_policy`): numpy on float64 weights, no torch at import, which spares each worker torch's
≈ 1.3 s import. The batch form gives each row exactly the single form's result, so that the vector env's
episodes equal the single env's bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

Layers = list[tuple[np.ndarray, np.ndarray]]
"""An MLP's (weight (out, in), bias (out,)) pairs, in order."""


def mlp_forward(layers: Layers, x: list[float] | np.ndarray, squash: bool) -> float:
    """The network's output for one input (in,): ReLU layers, the last one linear, tanh if `squash`."""
    x = np.asarray(x, dtype=np.float64)
    for w, b in layers[:-1]:
        x = np.maximum(w @ x + b, 0.0)
    w, b = layers[-1]
    out = float(w[0] @ x + b[0])
    return math.tanh(out) if squash else out


def mlp_forward_batch(layers: Layers, x: np.ndarray, squash: bool) -> np.ndarray:
    """The output for a batch (M, in) → (M,), each row exactly `mlp_forward`'s: a stacked matmul runs
    one matrix-vector product per row, with the summation order of the single product (a plain
    (M, in) @ (in, h) would not), and tanh is `math`'s (numpy's differs in the last bit)."""
    x = np.asarray(x, dtype=np.float64)
    for w, b in layers[:-1]:
        x = np.maximum(np.matmul(w, x[:, :, None])[:, :, 0] + b, 0.0)
    w, b = layers[-1]
    z = np.matmul(x[:, None, :], w[0][:, None])[:, 0, 0] + b[0]
    return np.array([math.tanh(value) for value in z.tolist()]) if squash else z


def hidden_batch(layers: Layers, x: np.ndarray) -> np.ndarray:
    """The last hidden layer's activations (M, h) of a batch (M, in): the features the output layer is
    linear in (GIRL and REINFORCE on the last layer). Plain matmuls: not for acting."""
    x = np.asarray(x, dtype=np.float64)
    for w, b in layers[:-1]:
        x = np.maximum(x @ w.T + b, 0.0)
    return x
