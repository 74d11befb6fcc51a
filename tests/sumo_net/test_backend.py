"""Any number of envs in one process: the first on libsumo, the others on their own sumo over TraCI, with
the same numbers; gymnasium's checker and Stable-Baselines3's vector envs, which build several."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sumo_net import ENV_ID, StopSignEnv, backend
from sumo_net.backend import DisplayError


def noisy_pedal(rng: np.random.Generator) -> np.ndarray:
    return np.array([rng.uniform(-0.4, 0.6)], dtype=np.float32)


def noisy_episode(env: StopSignEnv, seed: int) -> tuple[list[tuple[float, ...]], dict]:
    """A whole episode of a noisy pedal: every state, and the last info."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed, options={"initial_speed": 14.0})
    states = [env.state_values]
    while True:
        _, _, terminated, truncated, info = env.step(noisy_pedal(rng))
        states.append(env.state_values)
        if terminated or truncated:
            return states, info


@pytest.fixture
def two_envs():
    first, second = StopSignEnv(), StopSignEnv()
    yield first, second
    second.close()
    first.close()


def test_the_second_env_runs_on_traci_with_the_same_trajectory(two_envs):
    first, second = two_envs
    assert (first._simulation.kind, second._simulation.kind) == ("libsumo", "traci")
    on_libsumo, info_libsumo = noisy_episode(first, seed=11)
    on_traci, info_traci = noisy_episode(second, seed=11)
    assert len(on_libsumo) > 100
    assert on_traci == on_libsumo
    assert info_traci == info_libsumo


def test_interleaved_steps_do_not_disturb_each_other(two_envs):
    first, second = two_envs
    alone, _ = noisy_episode(first, seed=4)
    for env in two_envs:
        env.reset(seed=4, options={"initial_speed": 14.0})
    rngs = [np.random.default_rng(4), np.random.default_rng(4)]
    states: list[list[tuple[float, ...]]] = [[first.state_values], [second.state_values]]
    done = False
    while not done:
        for env, rng, trail in zip(two_envs, rngs, states, strict=True):
            _, _, terminated, truncated, _ = env.step(noisy_pedal(rng))
            trail.append(env.state_values)
            done = terminated or truncated
    assert states[0] == alone and states[1] == alone


def test_the_traci_cost_is_said_once(monkeypatch):
    monkeypatch.setattr(backend, "_warned", False)
    first = StopSignEnv()
    try:
        with pytest.warns(RuntimeWarning, match="TraCI: each SUMO call is a socket round trip"):
            StopSignEnv().close()
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            StopSignEnv().close()
    finally:
        first.close()


def test_closing_frees_the_libsumo_slot():
    first = StopSignEnv()
    assert first._simulation.kind == "libsumo"
    first.close()
    first.close()  # idempotent
    again = StopSignEnv()
    try:
        assert again._simulation.kind == "libsumo"
    finally:
        again.close()


def test_a_closed_traci_env_ends_its_sumo_process(two_envs):
    _, second = two_envs
    process = second.sumo._process
    second.close()
    assert process.poll() is not None


def test_check_env_on_the_registered_env():
    env = gym.make(ENV_ID)
    try:
        check_env(env.unwrapped)
    finally:
        env.close()


def test_human_rendering_without_a_display_is_one_clear_line(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(backend.sys, "platform", "linux")
    with pytest.raises(DisplayError, match="sumo-gui, which needs a display") as caught:
        StopSignEnv(render_mode="human")
    assert "\n" not in str(caught.value)
    assert "human" not in StopSignEnv.metadata["render_modes"] or backend.display_available()


def sumo_driven_episode(env: StopSignEnv) -> list[tuple[float, ...]]:
    """SUMO's driver model drives (an additional file through `load`), halting 3 m before the line."""
    env.reset(seed=2, options={"driver": {"accel": 2.0, "decel": 3.5, "sigma": 0.5}})
    env.halt_at(3.0)
    states, done = [env.state_values], False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
        states.append(env.state_values)
        done = terminated or truncated
    return states


def test_sumo_driving_is_the_same_on_both(two_envs):
    first, second = two_envs
    assert sumo_driven_episode(second) == sumo_driven_episode(first)
