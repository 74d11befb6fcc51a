"""Wrong types at the env API (issue 25): every argument, option and action of the single and the
vector env is checked at the edge (`sumo_net.env_inputs`), so a wrong one is one `InputError` naming
it, not an AttributeError, a TypeError or libsumo's "network not yet constructed"; a call on a closed
env, or a step before reset, is gymnasium's error for it (an `InputError` too)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from sumo_net import StopSignEnv
from sumo_net.env_inputs import STEP_LENGTH_RANGE
from sumo_net.errors import InputError
from sumo_net.vector_env import StopSignVectorEnv

BAD_RESETS = {
    "options a list": ({"options": [1, 2]}, "options"),
    "initial_speed text": ({"options": {"initial_speed": "fast"}}, "initial_speed"),
    "initial_speed numeric text": ({"options": {"initial_speed": "30"}}, "initial_speed"),
    "scenario a number": ({"options": {"scenario": 5}}, "scenario"),
    "scenario a list of numbers": ({"options": {"scenario": [5]}}, "scenario"),
    "start_position text": ({"options": {"start_position": "x"}}, "start_position"),
    "start_position off the route": ({"options": {"start_position": 1e6}}, "start_position"),
    "road a float": ({"options": {"road": 1.0}}, "road"),
    "unknown option": ({"options": {"initial_sped": 10.0}}, "initial_sped"),
    "seed text": ({"seed": "7"}, "seed"),
}
"""reset(**kwargs) that both envs refuse, and the name the message must hold."""

SINGLE_ONLY = {
    "driver a list": ({"options": {"driver": [1]}}, "driver"),
    "driver attribute a list": ({"options": {"driver": {"accel": [1]}}}, "accel"),
    "speed_mode text": ({"options": {"driver": {}, "speed_mode": "x"}}, "speed_mode"),
}

BAD_ACTIONS = {"text": "fast", "list of text": ["a"], "None": None, "bool": np.array([True])}


@pytest.fixture(scope="module")
def venv():
    with StopSignVectorEnv(2) as environment:
        yield environment


def one_line_naming(caught: pytest.ExceptionInfo, name: str) -> None:
    message = str(caught.value)
    assert "\n" not in message and name in message, message


@pytest.mark.parametrize("case", [*BAD_RESETS, *SINGLE_ONLY])
def test_single_env_refuses_bad_reset_arguments(env, case):
    kwargs, name = {**BAD_RESETS, **SINGLE_ONLY}[case]
    env.reset(seed=0)
    with pytest.raises(InputError) as caught:
        env.reset(**kwargs)
    one_line_naming(caught, name)
    obs, _ = env.reset(seed=0)  # the env still works
    assert env.observation_space.contains(obs)


@pytest.mark.parametrize("case", BAD_RESETS)
def test_vector_env_refuses_bad_reset_arguments(venv, case):
    kwargs, name = BAD_RESETS[case]
    venv.reset(seed=0)
    with pytest.raises(InputError) as caught:
        venv.reset(**kwargs)
    one_line_naming(caught, name)
    obs, _ = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)


@pytest.mark.parametrize("case", BAD_ACTIONS)
def test_single_env_refuses_actions_that_are_not_numbers(env, case):
    env.reset(seed=0)
    before = env.state_values
    with pytest.raises(InputError) as caught:
        env.step(BAD_ACTIONS[case])
    one_line_naming(caught, "action")
    assert env.state_values == before


@pytest.mark.parametrize("case", BAD_ACTIONS)
def test_vector_env_refuses_actions_that_are_not_numbers(venv, case):
    venv.reset(seed=0)
    before = venv.states.copy()
    action = BAD_ACTIONS[case]
    with pytest.raises(InputError) as caught:
        venv.step([action, action] if isinstance(action, str | None) else np.repeat(action, 2))
    one_line_naming(caught, "actions")
    np.testing.assert_array_equal(venv.states, before)


BAD_STEP_LENGTHS = [1e-4, 10.0, 0.0, -0.1, float("nan"), "0.1", True, 0.0155]
"""Too fine (SUMO refuses under 1 ms), too coarse, not positive, not a number, not whole ms."""


@pytest.mark.parametrize("step_length", BAD_STEP_LENGTHS, ids=repr)
@pytest.mark.parametrize(
    "make", [StopSignEnv, lambda **kw: StopSignVectorEnv(2, **kw)], ids=["env", "vector"]
)
def test_step_lengths_outside_the_range_are_refused(make, step_length):
    with pytest.raises(InputError) as caught:
        make(step_length=step_length)
    one_line_naming(caught, "step_length")


@pytest.mark.parametrize("step_length", STEP_LENGTH_RANGE)
def test_the_range_ends_drive(step_length):
    env = StopSignEnv(step_length=step_length)
    try:
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.array([-1.0]))
        assert info["state"]["t"] == pytest.approx(step_length)
    finally:
        env.close()


@pytest.mark.parametrize(
    "make",
    [
        lambda: StopSignEnv(scenario=5),
        lambda: StopSignEnv(render_mode="x"),
        lambda: StopSignVectorEnv(2, scenario=5),
    ],
    ids=["env scenario", "env render_mode", "vector scenario"],
)
def test_bad_constructor_arguments_are_refused(make):
    with pytest.raises(InputError) as caught:
        make()
    assert "\n" not in str(caught.value)


def closed(make):
    environment = make()
    environment.reset(seed=0)
    environment.close()
    return environment


MAKERS = {"env": StopSignEnv, "vector": lambda: StopSignVectorEnv(2)}
STEPS = {"env": np.zeros(1), "vector": np.zeros((2, 1))}


@pytest.mark.parametrize("kind", MAKERS)
def test_step_or_reset_after_close_is_gymnasiums_closed_error(kind):
    environment = closed(MAKERS[kind])
    for call in (lambda: environment.step(STEPS[kind]), environment.reset):
        with pytest.raises(gym.error.ClosedEnvironmentError) as caught:
            call()
        assert isinstance(caught.value, InputError)
        one_line_naming(caught, "closed")
    environment.close()  # closing again is harmless


@pytest.mark.parametrize("kind", MAKERS)
def test_step_before_reset_is_gymnasiums_reset_needed(kind):
    environment = MAKERS[kind]()
    try:
        with pytest.raises(gym.error.ResetNeeded) as caught:
            environment.step(STEPS[kind])
        assert isinstance(caught.value, InputError)
        one_line_naming(caught, "reset()")
    finally:
        environment.close()
