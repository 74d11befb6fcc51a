"""Non-finite and out-of-range values (issue 18, fault 3): actions, start speeds and policy
parameters are refused with a clear error instead of driving (a NaN pedal used to be full throttle)."""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from irl.policy import LinearGaussianPolicy
from sumo_net import Dynamics, StopSignEnv
from sumo_net.errors import InputError
from tests.helpers import apprentice_here as apprentice
from tests.reliability.helpers import assert_bad_input, snapshot


@pytest.fixture(scope="module")
def env():
    environment = StopSignEnv()
    yield environment
    environment.close()


BAD_ACTIONS = {
    "NaN": np.array([np.nan], dtype=np.float32),
    "+inf": np.array([np.inf]),
    "-inf": np.array([-np.inf]),
    "NaN scalar": float("nan"),
    "shape (2,)": np.array([0.5, -1.0]),
    "shape (1, 1)": np.array([[0.5]]),
    "shape (0,)": np.array([]),
}


@pytest.mark.parametrize("name", BAD_ACTIONS)
def test_non_finite_actions_are_refused(env, name):
    env.reset(seed=0)
    before = env.state_values
    with pytest.raises(InputError, match="action"):
        env.step(BAD_ACTIONS[name])
    assert env.state_values == before  # nothing was applied
    _, _, _, _, info = env.step(np.array([-1.0]))  # a good action still drives after the refusal
    assert info["state"]["v"] < before[1]


@pytest.mark.parametrize("action", [np.array([0.25]), 0.25, np.float32(0.25), [0.25]], ids=repr)
def test_one_pedal_value_is_accepted_in_every_form(env, action):
    env.reset(seed=0)
    _, _, _, _, info = env.step(action)
    assert info["state"]["a"] == pytest.approx(
        Dynamics().acceleration(0.25, info["state"]["v"]), abs=0.2
    )


@pytest.mark.parametrize("speed", [1000.0, 100.5, 42.0, -1.0, 0.0, math.nan, math.inf])
def test_out_of_range_initial_speeds_are_refused(env, speed):
    """The start speed (m/s) must lie in `sumo_net.ranges.START_SPEED_MS` (1–150 km/h), inside the
    observation space's range of v."""
    with pytest.raises(InputError, match="initial_speed"):
        env.reset(seed=0, options={"initial_speed": speed})
    obs, _ = env.reset(seed=0, options={"initial_speed": 41.0})
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("pedal", [math.nan, np.array([math.nan, 0.5])], ids=["float", "array"])
def test_dynamics_give_nan_for_a_nan_pedal_not_full_throttle(pedal):
    """`min(1.0, nan)` is 1.0: the clip must keep NaN, in the float and in the array formula."""
    dynamics = Dynamics()
    acceleration = np.atleast_1d(dynamics.acceleration(pedal, 10.0))
    assert np.isnan(acceleration[0])
    assert np.isnan(np.atleast_1d(dynamics.pedal(pedal, 10.0))[0])
    assert dynamics.acceleration(1.0, 10.0) > 0 and dynamics.pedal(100.0, 10.0) == 1.0


@pytest.fixture(scope="module")
def expert(tmp_path_factory):
    """Demonstrations and a good linear policy file (not fitted: only its parameters matter here)."""
    folder = tmp_path_factory.mktemp("expert")
    demos, policy = folder / "d.csv", folder / "expert.npz"
    args = ["--episodes", 4, "--bad", 0, "--workers", 0, "--out", demos]
    result = apprentice("demos", "generate", *args)
    assert result.returncode == 0, result.stderr
    LinearGaussianPolicy(np.linspace(-0.1, 0.1, 9), 0.1).save(policy)
    return demos, policy


def _theta(values: dict[int, float]):
    def change(policy: LinearGaussianPolicy) -> LinearGaussianPolicy:
        theta = policy.theta.copy()
        for index, value in values.items():
            theta[index] = value
        return policy.with_theta(theta)

    return change


BAD_POLICIES = {
    "θ NaN": (_theta({2: math.nan}), "θ is not finite"),
    "θ inf": (_theta({0: math.inf, 4: -math.inf}), "θ is not finite"),
    "σ 0": (lambda p: LinearGaussianPolicy(p.theta, 0.0, p.features), "σ = 0.0"),
    "σ negative": (lambda p: LinearGaussianPolicy(p.theta, -0.1, p.features), "σ = -0.1"),
    "σ NaN": (lambda p: LinearGaussianPolicy(p.theta, math.nan, p.features), "σ = nan"),
}


@pytest.mark.parametrize("name", BAD_POLICIES)
def test_policies_with_non_finite_parameters_are_refused(expert, tmp_path, name):
    from apprentice.learners import load_policy_file

    demos, good = expert
    change, problem = BAD_POLICIES[name]
    bad = tmp_path / "bad.npz"
    change(LinearGaussianPolicy.load(good)).save(bad)
    for load in (LinearGaussianPolicy.load, load_policy_file):
        with pytest.raises(InputError, match=problem) as caught:
            load(bad)
        assert str(bad) in str(caught.value)
    shutil.copy(demos, tmp_path / "d.csv")
    shutil.copy(demos.with_suffix(".json"), tmp_path / "d.json")
    before = snapshot(tmp_path)
    result = apprentice(
        "irl", "fit", "--demos", tmp_path / "d.csv", "--policy", bad, "--out", tmp_path / "girl.json"
    )
    assert_bad_input(result, "bad.npz", problem)
    assert snapshot(tmp_path) == before


def test_ddpg_policy_with_nan_weights_is_refused(tmp_path):
    from agent.actor import DDPGPolicy
    from apprentice.learners import load_policy_file
    from irl.policy_features import NAMES

    weights = (np.full((4, len(NAMES)), 0.1), np.array([[0.2, np.nan, 0.1, 0.0]]))
    path = tmp_path / "ddpg.pt"
    DDPGPolicy(weights, (np.zeros(4), np.zeros(1))).save(path)
    with pytest.raises(InputError, match="not all finite") as caught:
        load_policy_file(path)
    assert str(path) in str(caught.value)


CORRUPT_FILES = {
    "truncated": lambda data: data[:500],
    "cut in the middle": lambda data: data[: len(data) // 2],
    "not a zip": lambda data: b"garbage",
    "empty": lambda data: b"",
}


@pytest.mark.parametrize("name", CORRUPT_FILES)
def test_corrupt_policy_files_are_refused_in_one_line(expert, tmp_path, name):
    demos, good = expert
    bad = tmp_path / "bad.npz"
    bad.write_bytes(CORRUPT_FILES[name](good.read_bytes()))
    shutil.copy(demos, tmp_path / "d.csv")
    shutil.copy(demos.with_suffix(".json"), tmp_path / "d.json")
    before = snapshot(tmp_path)
    result = apprentice(
        "irl", "fit", "--demos", tmp_path / "d.csv", "--policy", bad, "--out", tmp_path / "girl.json"
    )
    assert_bad_input(result, "bad.npz", "not a policy file")
    assert snapshot(tmp_path) == before
