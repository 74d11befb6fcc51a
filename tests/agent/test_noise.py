"""The exploration noise (agent/noise.py): Algorithm 1's σ schedule and its draws, pinned."""

from __future__ import annotations

import numpy as np
import pytest

from agent.noise import GaussianPedalNoise
from sumo_net.errors import InputError

FIRST_NORMALS_SEED_0 = (0.1257302210933933, -0.1321048632913019, 0.6404226504432821, 0.10490011715303971)
"""The first standard normals of `np.random.default_rng(0)`: the draws DDPG's logs were made with."""


def test_sigma_decays_by_the_factor_per_learning_step():
    noise = GaussianPedalNoise(3.0)
    assert noise.decay == 0.999 and noise.side == "both"
    for _ in range(1000):
        noise.decay_step()
    assert noise.std == pytest.approx(3.0 * 0.999**1000, rel=1e-12)
    rng = np.random.default_rng(5)
    for _ in range(10):
        noise.sample(0.0, rng)  # drawing leaves σ alone
    assert noise.std == pytest.approx(3.0 * 0.999**1000, rel=1e-12)


def test_the_floor_holds_sigma_and_floor_zero_is_algorithm_1s_decay():
    floored = GaussianPedalNoise(0.1, 0.9, floor=0.03)
    sigmas = []
    for _ in range(30):
        floored.decay_step()
        sigmas.append(floored.std)
    assert sigmas[:11] == pytest.approx([0.1 * 0.9**k for k in range(1, 12)], rel=1e-12)  # above 0.03
    assert sigmas[11:] == [0.03] * 19  # 0.1 · 0.9¹² = 0.028 < 0.03: held at the floor from then on
    unfloored = GaussianPedalNoise(0.1, 0.9)  # floor 0: σ · decay bit for bit, as before the floor
    std = 0.1
    for _ in range(30):
        unfloored.decay_step()
        std *= 0.9
        assert unfloored.std == std
    for bad in (-0.01, 0.2):
        with pytest.raises(InputError, match="noise floor"):
            GaussianPedalNoise(0.1, floor=bad)


def test_draws_are_sigma_times_one_standard_normal_each():
    noise = GaussianPedalNoise(0.1)
    rng = np.random.default_rng(0)
    pedals = [noise.sample(0.2, rng) for _ in FIRST_NORMALS_SEED_0]
    assert pedals == [0.2 + 0.1 * z for z in FIRST_NORMALS_SEED_0]  # exact: same floats as before
    assert GaussianPedalNoise(0.1).offset(np.random.default_rng(0)) == 0.1 * FIRST_NORMALS_SEED_0[0]


def test_pedal_is_clipped_and_throttle_side_never_brakes_harder_than_the_actor():
    z0, z1 = FIRST_NORMALS_SEED_0[:2]  # σ = 10: ε = +1.26, then −1.32
    cases = (
        ("both", 0.5, [1.0, 0.5 + 10 * z1]),  # clipped at full throttle, then brakes below μ
        ("throttle", 0.5, [1.0, 0.0]),  # never below min(μ, 0) = 0
        ("both", -0.3, [-0.3 + 10 * z0, -1.0]),  # clipped at full brake
        ("throttle", -0.3, [-0.3 + 10 * z0, -0.3]),  # never below min(μ, 0) = μ
    )
    for side, mean, expected in cases:
        noise, rng = GaussianPedalNoise(10.0, side=side), np.random.default_rng(0)
        assert [noise.sample(mean, rng) for _ in expected] == expected, (side, mean)
    with pytest.raises(InputError, match="side"):
        GaussianPedalNoise(0.1, side="brake")


def test_state_round_trip_continues_the_schedule():
    noise = GaussianPedalNoise(0.1, 0.5, floor=0.01)
    for _ in range(3):
        noise.decay_step()
    restored = GaussianPedalNoise(0.1, 0.5)
    restored.load_state_dict(noise.state_dict())
    assert restored == noise
    for _ in range(3):  # 0.1 · 0.5⁴ < 0.01: the restored floor holds σ
        noise.decay_step()
        restored.decay_step()
    assert restored.std == noise.std == 0.01
