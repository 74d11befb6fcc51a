"""The numpy DDPG actor: a batch of observations acts exactly as each one alone."""

import itertools

import numpy as np

from agent.actor import DDPGPolicy


def test_act_batch_equals_one_observation_at_a_time():
    rng = np.random.default_rng(1)
    sizes = [9, 64, 64, 1]
    weights = tuple(rng.normal(0, 0.4, (b, a)) for a, b in itertools.pairwise(sizes))
    biases = tuple(rng.normal(0, 0.1, b) for b in sizes[1:])
    policy = DDPGPolicy(weights, biases)
    n = 500
    obs = np.column_stack(
        [rng.uniform(0, 30, n), rng.uniform(-5, 3, n), rng.uniform(-1, 900, n),
         np.full((n, 2), 60 / 3.6), rng.uniform(0, 1000, n)]
    ).astype(np.float32)  # fmt: skip
    for m in (1, 7, n):
        np.testing.assert_array_equal(policy.act_batch(obs[:m]), [policy(row) for row in obs[:m]])
