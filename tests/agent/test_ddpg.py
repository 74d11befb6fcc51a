"""DDPG (agent/ddpg.py): n-step targets by hand, deterministic and resumable runs, policy files, and
(slow) learning to stop on the paper's fixed reward, independent of GIRL."""

from __future__ import annotations

import json
import pickle
import shutil
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import torch

import agent.ddpg as ddpg
from agent.ddpg import (
    LOG_COLUMNS,
    WALL_TIME_COLUMNS,
    DDPGConfig,
    DDPGPolicy,
    Learner,
    NStepWriter,
    ReplayMemory,
    best_episode,
    finished,
    linear_layers,
    solved_episode,
    train_ddpg,
    training_start,
)
from irl.policy_features import features_from_observations
from irl.reward import Reward
from irl.reward_features import PAPER_WEIGHTS
from sumo_net import Case, RolloutPool, success
from sumo_net.errors import InputError

PAPER_REWARD = Reward(np.array(PAPER_WEIGHTS), "paper")
"""The paper's ω on the `paper` features: a fixed reward, so RL is tested apart from GIRL."""

TINY = DDPGConfig(max_episodes=6, memory_size=600, checkpoint_every=3, random_starts=1.0, seed=3)
"""Six short episodes (random starts along the road), learning from the second on, a checkpoint at 3."""


def comparable_log(folder) -> pd.DataFrame:
    """A run's log without its wall-time columns."""
    return pd.read_csv(folder / "ddpg_log.csv").drop(columns=list(WALL_TIME_COLUMNS))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ddpg") / "tiny"
    return train_ddpg(TINY, PAPER_REWARD, folder, progress=False), folder


def test_n_step_transitions_by_hand():
    memory = ReplayMemory(10)
    writer = NStepWriter(memory, n_step=2, gamma=0.5)
    phi = [[float(k)] * 9 for k in range(5)]
    for k, reward in enumerate([1.0, 2.0, 3.0, 4.0]):
        writer.add(phi[k], 0.1 * k, reward, phi[k + 1], terminated=k == 3, truncated=False)
    assert memory.size == 4
    np.testing.assert_allclose(memory.reward[:4, 0], [1 + 0.5 * 2, 2 + 0.5 * 3, 3 + 0.5 * 4, 4])
    np.testing.assert_allclose(
        memory.discount[:4, 0], [0.25, 0.25, 0.0, 0.0]
    )  # terminated: no bootstrap
    np.testing.assert_allclose(memory.next_obs[:4, 0], [2, 3, 4, 4])
    np.testing.assert_allclose(memory.action[:4, 0], [0.0, 0.1, 0.2, 0.3], rtol=1e-6)

    truncated = ReplayMemory(10)
    writer = NStepWriter(truncated, n_step=2, gamma=0.5)
    for k, reward in enumerate([1.0, 2.0, 3.0, 4.0]):
        writer.add(phi[k], 0.0, reward, phi[k + 1], terminated=False, truncated=k == 3)
    np.testing.assert_allclose(truncated.discount[:4, 0], [0.25, 0.25, 0.25, 0.5])  # bootstrap kept


def test_one_step_target_is_the_papers():
    memory = ReplayMemory(4)
    writer = NStepWriter(memory, n_step=1, gamma=0.99)
    writer.add([0.0] * 9, 0.5, -0.7, [1.0] * 9, terminated=False, truncated=False)
    writer.add([1.0] * 9, -0.5, -55.0, [2.0] * 9, terminated=True, truncated=False)
    np.testing.assert_allclose(memory.reward[:2, 0], [-0.7, -55.0])
    np.testing.assert_allclose(memory.discount[:2, 0], [0.99, 0.0])


def _log(greedy: list[tuple[bool, float]]) -> list[dict]:
    """Log rows with these (greedy_success, greedy_return), episodes 1, 2, …"""
    return [
        {"episode": i + 1, "greedy_success": ok, "greedy_return": ret}
        for i, (ok, ret) in enumerate(greedy)
    ]


def test_the_best_episode_is_the_best_greedy_success_and_patience_counts_from_it():
    log = _log([(False, -1.0), (True, -9.0), (True, -5.0), (False, -0.1), (True, -5.0), (True, -7.0)])
    assert best_episode(log) == 3  # the failure's higher return does not count; ties keep the first
    assert best_episode(_log([(False, -1.0)])) is None
    config = DDPGConfig(success_streak=2, patience=3, max_episodes=100)
    assert not finished(log[:5], config)  # solved at 2 (streak 2–3), best 3: 2 episodes since
    assert finished(log, config)  # 3 episodes past the best
    assert finished(log[:3], replace(config, patience=0))  # patience 0 stops at the streak
    assert not finished(_log([(False, 0.0)] * 5), config)
    assert finished(_log([(False, 0.0)] * 5), replace(config, max_episodes=5))


def test_solved_episode():
    assert solved_episode([False, True, True, False, True, True, True, True], 3) == 5
    assert solved_episode([True, True], 3) is None


def test_exploration_presets():
    paper = DDPGConfig(exploration="paper")
    assert (paper.noise_std, paper.noise_decay, paper.n_step, paper.random_starts) == (
        3.0,
        0.999,
        1,
        0.0,
    )
    assert paper.learning_starts == paper.memory_size == 15_000
    assert DDPGConfig(exploration="paper", n_step=5).n_step == 5  # a field given wins over the preset
    with pytest.raises(InputError, match="exploration"):
        DDPGConfig(exploration="random")
    assert DDPGConfig.from_dict(json.loads(json.dumps(DDPGConfig().as_dict()))) == DDPGConfig()


def test_random_starts_lie_on_lanes_and_can_stop(limit_drop_scenario):
    config = DDPGConfig(random_starts=1.0)
    rng = np.random.default_rng(0)
    stop = limit_drop_scenario.stop.position
    for _ in range(200):
        options = training_start(config, limit_drop_scenario, rng)
        position, speed = options["start_position"], options["initial_speed"]
        limit_drop_scenario.lane_at(position)  # raises in a junction or past the lanes
        assert position <= stop - config.start_margin
        assert speed**2 <= 2 * config.start_deceleration * (stop - position - 2.0) + 1e-9
        assert speed <= config.start_speeds[1]
    departure = training_start(DDPGConfig(random_starts=0.0), limit_drop_scenario, rng)
    assert departure == {"initial_speed": config.initial_speed, "start_position": None}


def test_short_run_writes_its_files(tiny_run):
    result, folder = tiny_run
    assert list(result.log.columns) == list(LOG_COLUMNS)
    assert len(result.log) == TINY.max_episodes
    assert result.log["critic_loss"].notna().sum() >= 3  # learning started with the tiny memory
    record = json.loads((folder / "config.json").read_text())
    assert DDPGConfig.from_dict(record["ddpg"]) == TINY
    assert record["reward"] == PAPER_REWARD.as_dict()
    checkpoint = torch.load(folder / "ddpg.pt", weights_only=True)
    assert len(checkpoint["log"]) == TINY.max_episodes
    assert len(comparable_log(folder)) == TINY.max_episodes
    assert DDPGPolicy.load(folder / "ddpg_policy.pt").info["episodes"] == TINY.max_episodes


def test_deterministic(tiny_run, tmp_path):
    _, folder = tiny_run
    train_ddpg(TINY, PAPER_REWARD, tmp_path, progress=False)
    pd.testing.assert_frame_equal(comparable_log(tmp_path), comparable_log(folder))


def test_resume_after_kill_matches_uninterrupted(tiny_run, tmp_path, monkeypatch):
    _, folder = tiny_run
    training = ddpg._training_episode

    def killed(run, env, layers, config, episode):
        if episode == 5:
            raise KeyboardInterrupt
        return training(run, env, layers, config, episode)

    monkeypatch.setattr(ddpg, "_training_episode", killed)
    with pytest.raises(KeyboardInterrupt):
        train_ddpg(TINY, PAPER_REWARD, tmp_path, progress=False)
    assert len(pd.read_csv(tmp_path / "ddpg_log.csv")) == 4  # one row past the checkpoint at 3
    monkeypatch.setattr(ddpg, "_training_episode", training)
    result = train_ddpg(TINY, PAPER_REWARD, tmp_path, resume=True, progress=False)
    pd.testing.assert_frame_equal(comparable_log(tmp_path), comparable_log(folder))
    assert len(result.log) == TINY.max_episodes


def test_resume_refuses_another_config(tiny_run, tmp_path):
    _, folder = tiny_run
    shutil.copy(folder / "ddpg.pt", tmp_path / "ddpg.pt")
    with pytest.raises(InputError, match="seed"):
        train_ddpg(DDPGConfig(**{**TINY.as_dict(), "seed": 4}), PAPER_REWARD, tmp_path, resume=True)


def test_policy_save_load_round_trip(tmp_path):
    actor = Learner(DDPGConfig(seed=1)).actor
    policy = DDPGPolicy.from_layers(linear_layers(actor), {"note": "round trip"})
    policy.save(tmp_path / "policy.pt")
    loaded = DDPGPolicy.load(tmp_path / "policy.pt")
    rng = np.random.default_rng(0)
    obs = np.column_stack([
        rng.uniform(0, 20, 50), rng.uniform(-5, 3, 50), rng.uniform(0, 400, 50),
        np.full(50, 60 / 3.6), np.full(50, 60 / 3.6), np.full(50, 1000.0),
    ]).astype(np.float32)  # fmt: skip
    with torch.no_grad():
        expected = actor(torch.tensor(features_from_observations(obs), dtype=torch.float32))[:, 0]
    for policy_ in (loaded, pickle.loads(pickle.dumps(loaded))):
        actions = np.array([policy_(o, rng) for o in obs])
        np.testing.assert_allclose(actions, expected.numpy(), atol=1e-6)
    assert loaded.info == {"note": "round trip"}


def test_policy_load_bad_files(tmp_path):
    (tmp_path / "garbage.pt").write_bytes(b"not a torch file")
    torch.save({"format": "something else"}, tmp_path / "other.pt")
    for name, match in (("missing.pt", "no such"), ("garbage.pt", "not a DDPG"), ("other.pt", "not a")):
        with pytest.raises(InputError, match=match) as error:
            DDPGPolicy.load(tmp_path / name)
        assert "\n" not in str(error.value)


@pytest.mark.slow
def test_make_trains_settings_learn_to_stop_from_30_to_70_kmh(tmp_path):
    # `make train`'s [ddpg]: the defaults with half the episodes from random starts at 30–70 km/h
    result = train_ddpg(DDPGConfig(random_starts=0.5), PAPER_REWARD, tmp_path, progress=False)
    assert result.solved_episode is not None
    speeds = (30, 50, 60, 70)
    with RolloutPool(workers=2) as pool:
        trajectories = pool.run(result.policy, [Case(kmh / 3.6, seed=kmh) for kmh in speeds])
    verdicts = {kmh: success(t) for kmh, t in zip(speeds, trajectories, strict=True)}
    assert all(v.success for v in verdicts.values()), {k: v.as_dict() for k, v in verdicts.items()}


def test_a_worker_unpickles_the_policy_without_importing_torch():
    # rollout workers get the policy with every work item: torch's import would cost each ≈ 1.3 s
    policy = DDPGPolicy.from_layers(linear_layers(Learner(DDPGConfig(seed=1)).actor))
    code = (
        "import pickle, sys; policy = pickle.loads(sys.stdin.buffer.read()); "
        "print('torch' in sys.modules, policy.weights[0].shape)"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], input=pickle.dumps(policy), capture_output=True, check=True
    )
    assert result.stdout.decode().split()[0] == "False"


def test_greedy_runs_from_several_starts_keep_the_worst_and_the_mean_return():
    from agent.greedy import GreedySettings, float64_layers, greedy_episode, rewarded_env

    layers = float64_layers(linear_layers(Learner(DDPGConfig(seed=2)).actor))
    settings = GreedySettings(seed=0, speeds=(), gamma=0.99, scenario=None)
    env = rewarded_env(settings, PAPER_REWARD)
    try:
        one = {v: greedy_episode(env, layers, replace(settings, speeds=(v,)), 1) for v in (8.0, 19.0)}
        both = greedy_episode(env, layers, replace(settings, speeds=(8.0, 19.0)), 1)
    finally:
        env.close()
    returns = [run["greedy_return"] for run in one.values()]
    assert both["greedy_return"] == pytest.approx(np.mean(returns))
    assert both["greedy_successes"] == sum(run["greedy_success"] for run in one.values())
    assert both["greedy_success"] == all(run["greedy_success"] for run in one.values())
    worst = min(one.values(), key=lambda run: (run["greedy_success"], run["greedy_return"]))
    assert both["greedy_steps"] == worst["greedy_steps"]
    assert both["greedy_outcome"] == worst["greedy_outcome"]


def test_greedy_speeds_must_be_positive():
    with pytest.raises(InputError, match="greedy_speeds"):
        DDPGConfig(greedy_speeds=(10.0, 0.0))
