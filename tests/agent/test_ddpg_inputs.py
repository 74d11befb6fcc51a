"""DDPG's input maps (agent/ddpg_inputs.py): the rules' inputs by hand, a batch row equal to one state
bit for bit, the policy file, the fast update, and the greedy check and the evaluation alike on them."""

from __future__ import annotations

import itertools
import pickle

import numpy as np
import pytest
import torch

from agent.actor import DDPGPolicy
from agent.ddpg import DDPGConfig, Learner, linear_layers, train_ddpg
from agent.ddpg_inputs import INPUTS, DDPGInputs, inputs_named
from agent.ddpg_update import _compare_paths
from agent.greedy import GreedySettings, drive_greedy, rewarded_egos
from irl.policy_features import batch_state_features
from irl.reward import Reward
from irl.reward_features import PAPER_WEIGHTS
from sumo_net import Case, RolloutPool
from sumo_net.dynamics import G
from sumo_net.errors import InputError
from sumo_net.ranges import KMH

PAPER_REWARD = Reward(np.array(PAPER_WEIGHTS), "paper")


def _observations(n: int, seed: int) -> np.ndarray:
    """n observations (n, 6) with a lower, an equal or a higher next limit, float32 as the env's."""
    rng = np.random.default_rng(seed)
    limits = np.array([30, 50, 70, 90]) * KMH
    return np.column_stack([
        rng.uniform(0, 30, n), rng.uniform(-5, 3, n), rng.uniform(-1, 1000, n),
        rng.choice(limits, n), rng.choice(limits, n), rng.uniform(0, 1000, n),
    ]).astype(np.float32)  # fmt: skip


def test_the_rules_inputs_by_hand():
    rules = DDPGInputs("policy+rules")
    # 72 km/h, 50 m before a drop from 90 to 36 km/h, 450 m before the line
    v, v_next, d_next, d_stop = 20.0, 10.0, 50.0, 450.0
    x = rules.single([v, 0.0, d_stop, 25.0, v_next, d_next])
    assert x[9:] == pytest.approx([(v**2 - v_next**2) / (2 * d_next) / G, v / 25.0, 3.0])
    assert rules.single([8.0, 0.0, 40.0, 25.0, v_next, d_next])[9] == 0.0  # below the next limit
    assert rules.single([v, 0.0, 40.0, 10.0, 25.0, d_next])[9] == 0.0  # the next limit is higher
    assert rules.single([v, 0.0, 40.0, 25.0, v_next, 0.0])[9] == 2.0  # capped at 2 g at the change
    assert rules.single([v, 0.0, 40.0, 25.0, v_next, 0.0])[11] == pytest.approx(0.4)


@pytest.mark.parametrize("name", INPUTS)
def test_a_batch_row_is_one_state_bit_for_bit(name):
    inputs, obs = DDPGInputs(name), _observations(2000, 0)
    batch = inputs(obs)
    assert batch.shape == (2000, inputs.width) and np.isfinite(batch).all()
    np.testing.assert_array_equal(batch, [inputs.single(row) for row in obs])
    np.testing.assert_array_equal(batch[:, :9], batch_state_features(obs))
    assert inputs_named(inputs.names) == name


def test_unknown_inputs_are_refused_in_one_line():
    with pytest.raises(InputError, match="inputs must be one of policy") as error:
        DDPGConfig(inputs="rules")
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="none of DDPG's"):
        inputs_named(["bias", "drag"])


def test_the_fast_update_is_the_autograd_one_on_the_rules_inputs():
    small = DDPGConfig(hidden=(8, 4), batch_size=16, memory_size=64, update="autograd")
    _compare_paths(DDPGConfig(**{**small.as_dict(), "inputs": "policy+rules"}))  # raises if not


def test_a_policy_on_the_rules_inputs_round_trips_and_acts_in_batches(tmp_path):
    config = DDPGConfig(seed=1, inputs="policy+rules")
    actor = Learner(config).actor
    assert actor[0].in_features == 12
    policy = DDPGPolicy.from_layers(linear_layers(actor), {"note": "rules"}, config.inputs)
    policy.save(tmp_path / "policy.pt")
    loaded = DDPGPolicy.load(tmp_path / "policy.pt")
    assert loaded.inputs == "policy+rules" and loaded.batch_features == config.input_map
    obs = _observations(300, 1)
    with torch.no_grad():
        expected = actor(torch.tensor(config.input_map(obs), dtype=torch.float32))[:, 0].numpy()
    for policy_ in (loaded, pickle.loads(pickle.dumps(loaded))):
        actions = np.array([policy_(row) for row in obs])
        np.testing.assert_allclose(actions, expected, atol=1e-6)
        np.testing.assert_array_equal(policy_.act_batch(obs), actions)


def test_a_policy_file_of_other_inputs_is_refused(tmp_path):
    rng = np.random.default_rng(2)
    sizes = [12, 8, 1]
    weights = tuple(rng.normal(0, 0.4, (b, a)) for a, b in itertools.pairwise(sizes))
    biases = tuple(rng.normal(0, 0.1, b) for b in sizes[1:])
    DDPGPolicy(weights, biases).save(tmp_path / "wrong.pt")  # 12-wide layers saved as φ's 9
    with pytest.raises(InputError, match="do not chain from 9 inputs") as error:
        DDPGPolicy.load(tmp_path / "wrong.pt")
    assert "\n" not in str(error.value)


def test_the_greedy_check_and_the_evaluation_drive_a_rules_policy_alike():
    # the training's greedy runs (`drive_greedy`, settings' inputs) and the evaluation's vector
    # rollout (the policy's `batch_features`) of one actor on the rules' inputs: the same episodes
    rng, sizes = np.random.default_rng(3), [12, 16, 1]
    weights = tuple(rng.normal(0, 0.5, (b, a)) for a, b in itertools.pairwise(sizes))
    biases = tuple(rng.normal(0, 0.1, b) for b in sizes[1:])
    policy = DDPGPolicy(weights, biases, inputs="policy+rules")
    speeds = (8.0, 13.0, 19.0)
    settings = GreedySettings(0, speeds, 0.99, None, inputs=DDPGInputs("policy+rules"))
    egos = rewarded_egos(settings, PAPER_REWARD, len(speeds))
    try:
        zeros = np.zeros(len(speeds), np.int64)
        layers = list(zip(weights, biases, strict=True))
        runs = drive_greedy(egos, [layers], zeros, zeros, np.array(speeds), 5, settings)
    finally:
        egos.env.close()  # frees this process's libsumo for the pool
    with RolloutPool(workers=0) as pool:
        trajectories = pool.run(policy, [Case(v, seed=5) for v in speeds])
    for run, trajectory in zip(runs, trajectories, strict=True):
        assert run["greedy_steps"] == len(trajectory.pedal)
        assert run["greedy_stop_distance"] == trajectory.d_final


def test_a_run_on_the_rules_inputs_with_two_egos_saves_a_policy_of_12_inputs(tmp_path):
    config = DDPGConfig(
        max_episodes=4, memory_size=400, random_starts=1.0, seed=3, n_envs=2, gradient_steps=2,
        inputs="policy+rules",
    )  # fmt: skip
    result = train_ddpg(config, PAPER_REWARD, tmp_path, progress=False)
    policy = DDPGPolicy.load(tmp_path / "ddpg_policy.pt")
    assert policy.inputs == "policy+rules" and policy.weights[0].shape == (64, 12)
    assert policy.info["ddpg"]["inputs"] == "policy+rules"
    assert result.log["greedy_return"].notna().all() and len(result.log) == 2
