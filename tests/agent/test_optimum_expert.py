"""The expert cloned from a reward's exact optimum (`agent.optimum_expert`), on real SUMO episodes."""

from __future__ import annotations

import numpy as np
import pytest

from agent.optimum_expert import NoisyDriver, optimum_demos
from agent.planner import PlannerGrid, plan
from irl.expert_fit import fit_expert
from irl.policy_io import ExpertClass
from irl.reward import Reward
from sumo_net import Case, RolloutPool
from sumo_net.env import DEFAULT_SCENARIO
from sumo_net.scenario import Scenario

GAMMA = 0.995
SIGMA = 0.05
COARSE = PlannerGrid(d_step=2.0, v_step=0.5)
"""A grid 4× coarser than the default, to keep the test fast."""
REWARD = Reward(np.array([0.6, 0.1, 0.3]), "smooth")
CASES = [Case(kmh / 3.6, seed=i) for i, kmh in enumerate((30, 70))]


@pytest.fixture(scope="module")
def demos():
    with RolloutPool(workers=0) as pool:
        return optimum_demos(pool, REWARD, GAMMA, Scenario.load(DEFAULT_SCENARIO), CASES, SIGMA, COARSE)


def test_the_noisy_driver_adds_its_noise_and_clips():
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    obs = np.zeros(12)
    draws = np.array([NoisyDriver(lambda o, r: 0.2, SIGMA)(obs, rng_a) for _ in range(4000)])
    assert draws.mean() == pytest.approx(0.2, abs=0.005)
    assert draws.std() == pytest.approx(SIGMA, rel=0.05)
    assert NoisyDriver(lambda o, r: 0.2, SIGMA)(obs, rng_b) == draws[0]
    clipped = [NoisyDriver(lambda o, r: -1.0, SIGMA)(obs, rng_a) for _ in range(200)]
    assert min(clipped) >= -1.0 and np.mean(np.equal(clipped, -1.0)) > 0.3


def test_the_demos_are_the_optimum_with_noise(demos):
    """Every episode stops (the optimum of a reward that weighs the stop); the pedals lie within the
    pedal's range, and their spread about the planner's own pedal on the same states is σ."""
    assert demos.n_episodes == len(CASES)
    assert set(demos.rows["outcome"]) == {"stopped"}
    pedals = demos.rows["pedal"].to_numpy()
    assert np.all(np.abs(pedals) <= 1.0)
    planner = plan(REWARD, GAMMA, Scenario.load(DEFAULT_SCENARIO), COARSE)
    inside = demos.rows[np.abs(pedals) < 1.0].iloc[::10]
    means = planner.action_values(inside["d_stop"].to_numpy(), inside["v"].to_numpy()).argmax(axis=1)
    noise = inside["pedal"].to_numpy() - planner.pedals[means]
    assert np.std(noise) == pytest.approx(SIGMA, rel=0.25)


@pytest.mark.slow
def test_the_clone_drives_like_the_optimum(demos):
    """The MLP fitted on the noisy optimum: σ near the noise, and its mean stops from every start with
    the optimum's own return under the reward to 0.5 % (ω*'s optimum brakes harder than
    `sumo_net.success` allows, so success is not the measure here)."""
    fit = fit_expert(demos, "all", policy_class=ExpertClass("mlp", hidden=(32,)))
    assert fit.policy.sigma == pytest.approx(SIGMA, rel=0.3)
    planner = plan(REWARD, GAMMA, Scenario.load(DEFAULT_SCENARIO), COARSE)
    with RolloutPool(workers=0) as pool:
        clone, optimum = pool.run(fit.policy.greedy(), CASES), pool.run(planner, CASES)
    for mine, best in zip(clone, optimum, strict=True):
        assert mine.outcome == "stopped"
        best_return = REWARD.discounted_return(best, GAMMA)
        assert REWARD.discounted_return(mine, GAMMA) == pytest.approx(best_return, rel=0.005)
