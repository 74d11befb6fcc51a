"""DDPG (agent/ddpg.py): n-step targets by hand, deterministic and resumable runs, policy files, and
(slow) learning to stop on the paper's fixed reward, independent of GIRL."""

from __future__ import annotations

import json
import pickle
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

import agent.ddpg as ddpg
from agent.actor import actor_forward
from agent.ddpg import (
    LOG_COLUMNS,
    WALL_TIME_COLUMNS,
    DDPGConfig,
    DDPGPolicy,
    Learner,
    NStepWriter,
    ReplayMemory,
    limits_ahead,
    linear_layers,
    lr_scale,
    train_ddpg,
    training_start,
)
from agent.ddpg_stop import (
    best_episode,
    finished,
    in_checks,
    solved,
    solved_check,
    solved_episode,
    stop_reason,
)
from agent.greedy import GreedySettings, episode_seed, float64_layers, greedy_batch, rewarded_egos
from irl.policy_features import features_from_observations, single_state_features
from irl.reward import Reward, WeightedReward
from irl.reward_features import PAPER_WEIGHTS
from sumo_net import Case, RolloutPool, success
from sumo_net.env import DEFAULT_SCENARIO, StopSignEnv
from sumo_net.errors import InputError
from sumo_net.trajectory import REACH_DECELERATION, START_REACH, Trajectory

PAPER_REWARD = Reward(np.array(PAPER_WEIGHTS), "paper")
"""The paper's ω on the `paper` features: a fixed reward, so RL is tested apart from GIRL."""

TINY = DDPGConfig(
    max_episodes=6, memory_size=600, checkpoint_every=3, random_starts=1.0, seed=3, n_envs=1,
    gradient_steps=1,
)  # fmt: skip
"""Six short episodes on one ego (random starts along the road), learning from the second on, a
checkpoint at 3."""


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
        {"episode": i + 1, "episodes": i + 1, "greedy_success": ok, "greedy_return": ret,
         "greedy_start_success": "S" if ok else "F"}
        for i, (ok, ret) in enumerate(greedy)
    ]  # fmt: skip


def _starts_log(verdicts: list[str]) -> list[dict]:
    """Log rows of checks from several starts ("SF…" per check), returns rising, 3 episodes a row."""
    return [
        {"episode": i + 1, "episodes": 3 * (i + 1), "greedy_success": set(v) == {"S"},
         "greedy_return": float(i), "greedy_start_success": v}
        for i, v in enumerate(verdicts)
    ]  # fmt: skip


def test_the_stop_rule_fires_on_a_streak_per_start_not_of_all_starts_at_once():
    # the two starts fail by turns: never two all-start successes in a row, yet each start has 3
    log = _starts_log(["SS", "SF", "SS", "FS", "SS", "SS", "SF", "SS", "FS", "FS"])
    config = DDPGConfig(success_streak=3, patience=2, max_episodes=1000, n_envs=1)
    assert solved_episode([row["greedy_success"] for row in log], 3) is None
    assert solved(log[:4], 3) is None  # start 1: S S S, start 2: S F S F
    assert solved(log, 3) == 3  # start 1's streak is checks 1–3, start 2's checks 3–5
    assert not finished(log[:6], config)  # met at check 5, best (check 6) was just now
    assert not finished(log[:9], config)  # the best is now check 8 (all S, highest return)
    assert finished(log, config)  # two checks past it
    reason = stop_reason(log, config, (8.0, 19.0))
    assert "solved at check 5" in reason and "29 km/h, 68 km/h" in reason, reason


def test_streak_and_patience_stay_in_training_episodes_with_several_egos():
    # three egos: a check covers 3 episodes, so a streak of 6 episodes is 2 checks, patience 4 is 2
    log = _starts_log(["FF", "SF", "SS", "FS", "SF", "SF", "SF"])
    config = DDPGConfig(success_streak=6, patience=4, max_episodes=1000, n_envs=3)
    assert in_checks(6, config) == 2 and in_checks(4, config) == 2 and in_checks(7, config) == 3
    assert solved_check(log[:3], config) is None and solved_check(log[:5], config) == 3
    assert not finished(log[:5], config)  # met at check 4, best at 3: one check since
    assert finished(log[:6], config)  # two checks (6 episodes ≥ 4) past the met check
    assert "2 greedy successes in a row" in stop_reason(log[:6], config, (8.0, 19.0))


def test_the_log_says_in_words_why_a_run_never_solved():
    log = _starts_log(["SF", "FS"] * 5)
    config = DDPGConfig(success_streak=3, max_episodes=30, n_envs=1)
    assert finished(log, config) and solved(log, 3) is None
    reason = stop_reason(log, config, (8.0, 19.0))
    assert "30 training episodes, 10 greedy checks" in reason
    assert "never fired" in reason and "29 km/h 1, 68 km/h 1" in reason, reason
    assert "no check succeeded from every start" in reason
    assert "check 10, the best" in stop_reason(_starts_log(["SF"] * 9 + ["SS"]), config, (8.0, 19.0))


def test_the_best_episode_is_the_best_greedy_success_and_patience_counts_from_it():
    log = _log([(False, -1.0), (True, -9.0), (True, -5.0), (False, -0.1), (True, -5.0), (True, -7.0)])
    assert best_episode(log) == 3  # the failure's higher return does not count; ties keep the first
    assert best_episode(_log([(False, -1.0)])) is None
    config = DDPGConfig(success_streak=2, patience=3, max_episodes=100, n_envs=1)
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


def test_fair_random_starts_are_within_reach_of_the_limits_ahead(limit_drop_scenario):
    """Drawn up to 90 km/h, a `fair` start is never above 1.3 × the limit where it lies, nor too fast
    to reach the 40 km/h from 150 m at 2.5 m/s²; the stretch before the drop still gets starts above
    the 60 km/h the default draws up to."""
    road = limit_drop_scenario
    assert limits_ahead(road, 100.0) == [(0.0, road.limit_at(100.0)), (50.0, road.limits[1].speed)]
    assert limits_ahead(road, 200.0) == [(0.0, road.limits[1].speed)]
    config = DDPGConfig(random_starts=1.0, start_cap="fair", start_speeds=(30 / 3.6, 90 / 3.6))
    rng, fastest = np.random.default_rng(0), 0.0
    for _ in range(300):
        options = training_start(config, road, rng)
        position, speed = options["start_position"], options["initial_speed"]
        assert speed <= START_REACH * road.limit_at(position) + 1e-9
        if position < 150.0:
            assert speed**2 <= (40 / 3.6) ** 2 + 2 * REACH_DECELERATION * (150.0 - position) + 1e-9
            fastest = max(fastest, speed)
    assert fastest > 60 / 3.6
    with pytest.raises(InputError, match="start_cap"):
        DDPGConfig(start_cap="none")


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
    training = ddpg.training_round

    def killed(run, egos, layers, config, episodes):
        if episodes[0] == 5:
            raise KeyboardInterrupt
        return training(run, egos, layers, config, episodes)

    monkeypatch.setattr(ddpg, "training_round", killed)
    with pytest.raises(KeyboardInterrupt):
        train_ddpg(TINY, PAPER_REWARD, tmp_path, progress=False)
    assert len(pd.read_csv(tmp_path / "ddpg_log.csv")) == 4  # one row past the checkpoint at 3
    monkeypatch.setattr(ddpg, "training_round", training)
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
def test_the_shipped_roads_settings_learn_to_stop_from_30_to_70_kmh(tmp_path):
    # configs/shipped.toml's [ddpg]: the defaults with half the episodes from random starts at 30–70 km/h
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


def _single_env_greedy(env, layers, v0: float, seed: int) -> dict:
    """A greedy run on the single env, step by step: what the batch must equal for each start."""
    obs, _ = env.reset(seed=seed, options={"initial_speed": v0})
    states, pedals, ret, discount = [env.unwrapped.state_values], [], 0.0, 1.0
    while True:
        pedals.append(actor_forward(layers, single_state_features(obs)))
        obs, r, terminated, truncated, info = env.step(np.array([pedals[-1]], dtype=np.float32))
        states.append(env.unwrapped.state_values)
        ret, discount = ret + discount * r, discount * 0.99
        if terminated or truncated:
            verdict = success(Trajectory(np.array(states), np.array(pedals), info["outcome"],
                                         info["d_final"]))  # fmt: skip
            return {"greedy_steps": len(pedals), "greedy_return": ret,
                    "greedy_outcome": info["outcome"], "greedy_success": bool(verdict.success),
                    "greedy_stop_distance": float(info["d_final"])}  # fmt: skip


def test_greedy_batch_equals_each_start_on_the_single_env_and_keeps_the_worst():
    layers = float64_layers(linear_layers(Learner(DDPGConfig(seed=2)).actor))
    speeds = (8.0, 13.0, 19.0)
    settings = GreedySettings(seed=0, speeds=speeds, gamma=0.99, scenario=None)
    egos = rewarded_egos(settings, PAPER_REWARD, 5)
    try:
        batch = greedy_batch(egos, layers, settings, 1, first=2)
        again = greedy_batch(egos, layers, settings, 1, first=2)
    finally:
        egos.env.close()  # frees this process's libsumo for the single env
    single = WeightedReward(StopSignEnv(), PAPER_REWARD, 0.99)
    try:
        one = [_single_env_greedy(single, layers, v, episode_seed(0, 1, "greedy")) for v in speeds]
    finally:
        single.close()
    assert batch == again
    assert batch["greedy_return"] == np.mean([run["greedy_return"] for run in one])
    assert batch["greedy_steps"] == sum(run["greedy_steps"] for run in one)  # every start counted
    assert batch["greedy_successes"] == sum(run["greedy_success"] for run in one)
    assert batch["greedy_start_success"] == "".join("SF"[not run["greedy_success"]] for run in one)
    worst = min(one, key=lambda run: (run["greedy_success"], run["greedy_return"]))
    for key in ("greedy_outcome", "greedy_stop_distance"):
        assert batch[key] == worst[key]


def test_every_road_checks_drive_each_road_from_each_start(limit_drop_scenario):
    """`greedy_roads = "every"`: one check drives both roads from both starts (road-major), each run
    as the check of that road alone in turn."""
    layers = float64_layers(linear_layers(Learner(DDPGConfig(seed=2)).actor))
    roads = (str(DEFAULT_SCENARIO), str(limit_drop_scenario.folder))
    every = GreedySettings(seed=0, speeds=(8.0, 13.0), gamma=0.99, scenario=roads, every_road=True)
    turn = replace(every, every_road=False)
    assert (every.cases(), turn.cases()) == (4, 2)
    egos = rewarded_egos(every, PAPER_REWARD, 5)
    try:
        batch = greedy_batch(egos, layers, every, 1, first=1)
        alone = [greedy_batch(egos, layers, turn, episode, first=1) for episode in (1, 2)]
    finally:
        egos.env.close()
    assert [run["greedy_road"] for run in alone] == [0, 1]  # the roads in turn
    assert batch["greedy_start_success"] == "".join(run["greedy_start_success"] for run in alone)
    assert batch["greedy_steps"] == sum(run["greedy_steps"] for run in alone)
    assert batch["greedy_return"] == pytest.approx(np.mean([run["greedy_return"] for run in alone]))


def test_every_road_keeps_the_most_successes_and_is_solved_by_one_check_of_all():
    rows = _log([(False, -0.3), (False, -0.9), (True, -2.0), (False, -0.1), (True, -1.0)]
                + [(False, -5.0)] * 2)  # fmt: skip
    for row, successes in zip(rows, (3, 5, 6, 5, 6, 0, 0), strict=True):
        row["greedy_successes"], row["greedy_start_success"] = successes, "S" * successes
    assert best_episode(rows) == 5  # the best return among the successes everywhere
    assert best_episode(rows[:2]) is None
    assert best_episode(rows[:2], partial=True) == 2  # the most successes beats a better return
    config = DDPGConfig(greedy_roads="every", patience=2, max_episodes=100, n_envs=1)
    assert solved_check(rows, config) == 3
    assert not finished(rows[:6], config)  # best at 5
    assert finished(rows, config)
    assert "solved at check 3" in stop_reason(rows, config, (8.0,))
    assert "never fired" in stop_reason(rows[:2], config, (8.0,))


TINY_EGOS = replace(TINY, n_envs=3, max_episodes=7, gradient_steps=-1, checkpoint_every=2)
"""Seven episodes on three egos (rounds of 3, 3 and 1), an update per env step collected."""


def killed_then_resumed(config: DDPGConfig, folder: Path, monkeypatch, at_episode: int) -> None:
    """Train into `folder`, killed (KeyboardInterrupt) as the round from `at_episode` begins, then
    resumed to the end."""
    training = ddpg.training_round

    def killed(run, egos, layers, config, episodes):
        if episodes[0] == at_episode:
            raise KeyboardInterrupt
        return training(run, egos, layers, config, episodes)

    monkeypatch.setattr(ddpg, "training_round", killed)
    with pytest.raises(KeyboardInterrupt):
        train_ddpg(config, PAPER_REWARD, folder, progress=False)
    monkeypatch.setattr(ddpg, "training_round", training)
    train_ddpg(config, PAPER_REWARD, folder, resume=True, progress=False)


def test_several_egos_fill_one_memory_reproducibly_and_resume(tmp_path, monkeypatch):
    result = train_ddpg(TINY_EGOS, PAPER_REWARD, tmp_path / "a", progress=False)
    log = result.log
    assert log["episodes"].tolist() == [3, 6, 7] and log["episode"].tolist() == [1, 2, 3]
    assert log["env_steps"].iloc[-1] == log["steps"].sum()
    assert log["start_d_stop"].nunique() > 1  # ego 0's random starts differ between rounds
    checkpoint = torch.load(tmp_path / "a" / "ddpg.pt", weights_only=True)
    assert checkpoint["memory"]["size"] == min(log["steps"].sum(), TINY.memory_size)
    assert log["critic_loss"].notna().any()
    train_ddpg(TINY_EGOS, PAPER_REWARD, tmp_path / "b", progress=False)
    pd.testing.assert_frame_equal(comparable_log(tmp_path / "b"), comparable_log(tmp_path / "a"))
    killed_then_resumed(TINY_EGOS, tmp_path / "c", monkeypatch, at_episode=7)
    pd.testing.assert_frame_equal(comparable_log(tmp_path / "c"), comparable_log(tmp_path / "a"))


def test_one_ego_with_one_update_per_step_is_the_single_env_run(tiny_run, tmp_path):
    # a second ego changes the memory's contents: the first round's steps are two episodes'
    two = train_ddpg(replace(TINY, n_envs=2, max_episodes=2), PAPER_REWARD, tmp_path, progress=False)
    one, _ = tiny_run
    assert two.log["steps"].iloc[0] > one.log["steps"].iloc[0]
    assert two.log["start_d_stop"].iloc[0] == one.log["start_d_stop"].iloc[0]  # ego 0's start


def test_vector_settings_are_checked():
    for bad in ({"n_envs": 0}, {"train_freq": 0}, {"gradient_steps": 0}, {"update": "jit"}):
        with pytest.raises(InputError, match=next(iter(bad))):
            DDPGConfig(**bad)
    assert DDPGConfig(gradient_steps=-1).gradient_steps == -1


def test_greedy_speeds_must_be_positive():
    with pytest.raises(InputError, match="greedy_speeds"):
        DDPGConfig(greedy_speeds=(10.0, 0.0))


def test_td3_options_are_checked():
    bad_values = ({"policy_delay": 0}, {"target_noise": -0.1}, {"target_noise_clip": 0.0},
                  {"target_noise_clip": 3.0}, {"twin_critics": 1})  # fmt: skip
    for bad in bad_values:
        with pytest.raises(InputError, match=next(iter(bad))):
            DDPGConfig(**bad)


def test_td3_resume_after_kill_matches_uninterrupted(tiny_run, tmp_path, monkeypatch):
    td3 = replace(TINY, twin_critics=True, target_noise=0.2, policy_delay=2, max_episodes=5)
    whole = train_ddpg(td3, PAPER_REWARD, tmp_path / "whole", progress=False)
    assert whole.log["critic_loss"].notna().sum() >= 2
    killed_then_resumed(td3, tmp_path / "cut", monkeypatch, at_episode=5)
    pd.testing.assert_frame_equal(comparable_log(tmp_path / "cut"), comparable_log(tmp_path / "whole"))
    ddpg_losses = tiny_run[0].log["critic_loss"].iloc[:5].dropna()
    assert not np.allclose(whole.log["critic_loss"].dropna(), ddpg_losses)  # the mends change it


def test_learning_rates_decay_linearly_to_zero_and_resume(tiny_run, tmp_path, monkeypatch):
    decayed = replace(TINY, lr_decay_from=0.5)  # 6 episodes: rates 1 for rounds after 0–3, then 2/3, 1/3
    assert [lr_scale(decayed, done) for done in range(6)] == [1.0, 1.0, 1.0, 1.0, 2 / 3, 1 / 3]
    assert {lr_scale(TINY, done) for done in range(6)} == {1.0}
    assert lr_scale(replace(TINY, lr_decay_from=0.0), 3) == 0.5
    whole = train_ddpg(decayed, PAPER_REWARD, tmp_path / "whole", progress=False)
    state = torch.load(tmp_path / "whole" / "ddpg.pt", weights_only=True)["networks"]
    assert state["actor_opt"]["param_groups"][0]["lr"] == pytest.approx(TINY.actor_lr / 3)
    assert state["critic_opt"]["param_groups"][0]["lr"] == pytest.approx(TINY.critic_lr / 3)
    plain = tiny_run[0].log
    assert whole.log["critic_loss"].iloc[:4].equals(plain["critic_loss"].iloc[:4])  # rates 1 so far
    assert not np.allclose(whole.log["critic_loss"].iloc[4:], plain["critic_loss"].iloc[4:])
    killed_then_resumed(decayed, tmp_path / "cut", monkeypatch, at_episode=5)  # checkpoint at 3
    pd.testing.assert_frame_equal(comparable_log(tmp_path / "cut"), comparable_log(tmp_path / "whole"))
    with pytest.raises(InputError, match="lr_decay_from"):
        DDPGConfig(lr_decay_from=1.5)
