"""DDPG's actor kept on a validation batch of the training roads (agent/ddpg_keep.py): the candidates,
the validation's cases, the kept actor the validation's best, and a run that uses it (real SUMO)."""

from __future__ import annotations

import copy
import functools
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import torch

import agent.ddpg_keep as keep
from agent.ddpg import DDPGConfig, DDPGPolicy, Learner, linear_layers, train_ddpg
from agent.ddpg_keep import ActorAverage, Candidates, keep_by_validation, validation_cases
from agent.greedy import drive_greedy, episode_seed, float64_layers, rewarded_egos
from irl.reward import Reward
from irl.reward_features import PAPER_WEIGHTS
from sumo_net import DEFAULT_SCENARIO, Scenario
from sumo_net.errors import InputError
from sumo_net.trajectory import fair_start_on
from tests.agent.test_ddpg import TINY, comparable_log, killed_then_resumed

PAPER_REWARD = Reward(np.array(PAPER_WEIGHTS), "paper")

IDM_WEIGHTS = torch.tensor([0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0])
"""φ's IDM terms: free road − (s*/s)² to the line − (s*/s)² to a lower limit (`irl.policy_features`):
an actor tanh(g · IDM_WEIGHTS · φ) that stops at the line from most starts."""


@functools.cache
def _untrained_actor(hidden: tuple[int, ...]) -> torch.nn.Sequential:
    """An actor network of these widths (a learner is slow to build; its actor is copied)."""
    return Learner(DDPGConfig(hidden=hidden)).actor


def idm_actor(config: DDPGConfig, gain: float) -> torch.nn.Sequential:
    """The config's actor network set to μ(φ) = tanh(gain · IDM_WEIGHTS · φ): the first layer's two
    units hold (w·φ)₊ and (−w·φ)₊, the second passes them on, the last takes their difference."""
    actor = copy.deepcopy(_untrained_actor(config.hidden))
    linear = [m for m in actor if isinstance(m, torch.nn.Linear)]
    with torch.no_grad():
        for layer in linear:
            layer.weight.zero_()
            layer.bias.zero_()
        linear[0].weight[0], linear[0].weight[1] = gain * IDM_WEIGHTS, -gain * IDM_WEIGHTS
        linear[1].weight[0, 0] = linear[1].weight[1, 1] = 1.0
        linear[2].weight[0, 0], linear[2].weight[0, 1] = 1.0, -1.0
    return actor


def _row(check: int, road: int, ret: float, ok: bool = True) -> dict:
    return {"episode": check, "greedy_road": road, "greedy_return": ret, "greedy_success": ok}


@pytest.fixture(scope="module")
def two_roads(limit_drop_scenario) -> DDPGConfig:
    """Validation on the default road and the limit-drop road, 3 starts each."""
    roads = (str(DEFAULT_SCENARIO), str(limit_drop_scenario.folder))
    return DDPGConfig(seed=3, scenario=roads, keep="validation", keep_per_road=4, validation_starts=3)


def test_candidates_are_each_roads_best_successes_and_survive_a_checkpoint(tmp_path):
    config = DDPGConfig(seed=1)
    candidates = Candidates(per_road=2)
    offers = [_row(1, 0, -0.5), _row(2, 0, -0.1, ok=False), _row(3, 1, -0.9), _row(4, 0, -0.3),
              _row(5, 0, -0.4), _row(6, 1, -0.9), _row(7, 0, -0.2)]  # fmt: skip
    for row in offers:
        candidates.offer(row, idm_actor(config, 0.01 * row["episode"]))
    # road 0: the failure 2 never, then the best two of 1, 4, 5, 7; road 1: 3 and 6 (a tie kept)
    assert [e["check"] for e in candidates.entries()] == [3, 4, 6, 7]
    torch.save(candidates.state_dict(), tmp_path / "c.pt")
    again = Candidates(per_road=2)
    again.load_state_dict(torch.load(tmp_path / "c.pt", weights_only=True))
    again.offer(_row(8, 1, -0.95), idm_actor(config, 1.0))  # worse than both of road 1's
    again.offer(_row(9, 0, -0.25), idm_actor(config, 0.09))  # between 7 and 4: 4 goes
    assert [e["check"] for e in again.entries()] == [3, 6, 7, 9]
    kept = next(e for e in again.entries() if e["check"] == 7)["actor"]
    assert torch.equal(kept["0.weight"][0], 0.07 * IDM_WEIGHTS)  # the weights of check 7's actor


def test_validation_cases_are_fair_their_own_stream_and_seeded(two_roads, limit_drop_scenario):
    scenarios = [Scenario.load(DEFAULT_SCENARIO), limit_drop_scenario]
    roads, speeds = validation_cases(two_roads, scenarios)
    again = validation_cases(two_roads, scenarios)
    other = validation_cases(replace(two_roads, seed=4), scenarios)
    assert np.array_equal(roads, again[0]) and np.array_equal(speeds, again[1])
    assert not np.array_equal(speeds, other[1])
    low, high = two_roads.validation_speeds
    assert np.all((speeds >= low) & (speeds <= high))
    for road, speed in zip(roads, speeds, strict=True):
        assert fair_start_on(speed, scenarios[road]) == speed  # already capped
    for r in (0, 1):  # per road, at most the draws, none twice
        mine = speeds[roads == r]
        assert 1 <= len(mine) <= two_roads.validation_starts and len(set(mine)) == len(mine)


def test_the_kept_actor_is_the_validations_best(two_roads, tmp_path, monkeypatch):
    """Four IDM-like actors of rising gain and an untrained last one: the kept one has the most
    validation successes, then the best mean return, and each candidate's runs are the same driven
    alone in a simulation of its own as in the groups of one."""
    candidates = Candidates(per_road=4)
    for check, gain in enumerate((0.05, 0.15, 0.3, 0.6), start=1):
        candidates.offer(_row(check, 0, -float(check)), idm_actor(two_roads, gain))
    last = {"check": 9, "actor": Learner(two_roads).actor.state_dict()}
    kept = keep_by_validation(candidates, last, two_roads, PAPER_REWARD, tmp_path)
    table = pd.read_csv(tmp_path / "validation.csv")
    cases = pd.read_csv(tmp_path / "validation_cases.csv")
    assert list(table["check"]) == [1, 2, 3, 4, 9]
    assert set(table["validation_cases"]) == {len(cases)}
    best = table.sort_values(["validation_successes", "validation_return", "check"],
                             ascending=[False, False, True]).iloc[0]  # fmt: skip
    assert table["kept"].sum() == 1 and table.loc[table["kept"], "check"].item() == best["check"]
    assert kept["check"] == best["check"] and kept["validation_successes"] > 0
    assert table["validation_successes"].nunique() > 1  # the actors differ, so the choice is real
    assert table["validation_return"].idxmax() != table["kept"].idxmax()  # successes come first
    entry = next(e for e in candidates.entries() if e["check"] == kept["check"])
    assert all(torch.equal(kept["actor"][k], v) for k, v in entry["actor"].items())

    monkeypatch.setattr(keep, "SIMULATION_EGOS", 1)  # now one candidate per simulation
    keep_by_validation(candidates, last, two_roads, PAPER_REWARD, tmp_path / "alone")
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "alone" / "validation.csv"), table)

    road, speeds = cases["road"].to_numpy(), cases["speed"].to_numpy()
    seed = episode_seed(3, 0, "validation")
    egos = rewarded_egos(two_roads.greedy_settings(), PAPER_REWARD, len(road) + 2)
    try:  # the kept actor alone, on egos 2… of another simulation
        runs = drive_greedy(
            egos,
            [float64_layers(linear_layers(idm_actor(two_roads, 0.3)))],
            np.zeros(len(road), np.int64),
            road,
            speeds,
            seed,
            two_roads.greedy_settings(),
            2,
        )
    finally:
        egos.env.close()
    assert kept["check"] == 3  # gain 0.3
    assert "".join("SF"[not run["greedy_success"]] for run in runs) == best["validation_success"]
    assert np.mean([run["greedy_return"] for run in runs]) == pytest.approx(best["validation_return"])


def test_a_run_kept_by_validation_saves_that_actor_and_resumes_to_it(two_roads, tmp_path, monkeypatch):
    config = replace(TINY, scenario=two_roads.scenario, greedy_speeds=(8.0, 13.0), keep="validation",
                     validation_starts=1, max_episodes=4)  # fmt: skip
    result = train_ddpg(config, PAPER_REWARD, tmp_path / "whole", progress=False)
    table = pd.read_csv(tmp_path / "whole" / "validation.csv")
    kept = table.loc[table["kept"], "check"].item()
    policy = DDPGPolicy.load(tmp_path / "whole" / "ddpg_policy.pt")
    assert policy.info["policy_episode"] == kept and "kept by validation" in result.stop_reason
    train_ddpg(replace(config, keep="greedy"), PAPER_REWARD, tmp_path / "g", progress=False)
    assert comparable_log(tmp_path / "g").equals(comparable_log(tmp_path / "whole"))  # same training
    killed_then_resumed(config, tmp_path / "cut", monkeypatch, at_episode=4)  # checkpoint at 3
    assert comparable_log(tmp_path / "cut").equals(comparable_log(tmp_path / "whole"))
    assert pd.read_csv(tmp_path / "cut" / "validation.csv").equals(table)
    resumed = DDPGPolicy.load(tmp_path / "cut" / "ddpg_policy.pt")
    assert all(np.array_equal(a, b) for a, b in zip(resumed.weights, policy.weights, strict=True))


def test_the_actor_average_is_the_warmed_up_exponential_average_and_survives_a_checkpoint():
    config = DDPGConfig(seed=1)
    actor = idm_actor(config, 0.0)
    average = ActorAverage(0.5, actor)
    first = actor[0].weight.detach().clone()  # zero but for the IDM rows' gain 0
    expected = first.clone()
    for k, gain in enumerate((1.0, 2.0, 4.0), start=1):  # β_k = 2/11, 3/12, 4/13 (the warm-up's)
        with torch.no_grad():
            actor[0].weight.copy_(idm_actor(config, gain)[0].weight)  # the optimiser's in-place step
        average.step()
        beta = min(0.5, (1 + k) / (10 + k))
        expected = beta * expected + (1 - beta) * actor[0].weight.detach()
    torch.testing.assert_close(average.actor()["0.weight"], expected)
    assert set(average.actor()) == set(actor.state_dict())
    again = ActorAverage(0.5, idm_actor(config, 0.0))
    again.load_state_dict(average.state_dict())
    assert again.updates == 3 and torch.equal(again.actor()["0.weight"], expected)


def test_averaged_actors_join_the_validation_and_resume_to_the_same_choice(
    two_roads, tmp_path, monkeypatch
):
    config = replace(TINY, scenario=two_roads.scenario, greedy_speeds=(8.0, 13.0), keep="validation",
                     validation_starts=1, max_episodes=4, actor_averages=(0.9, 0.99))  # fmt: skip
    train_ddpg(config, PAPER_REWARD, tmp_path / "whole", progress=False)
    table = pd.read_csv(tmp_path / "whole" / "validation.csv")
    plain = replace(config, actor_averages=())
    train_ddpg(plain, PAPER_REWARD, tmp_path / "plain", progress=False)
    assert comparable_log(tmp_path / "plain").equals(comparable_log(tmp_path / "whole"))
    alone = pd.read_csv(tmp_path / "plain" / "validation.csv").drop(columns="kept")
    mine = table[~table["source"].str.contains("average")].drop(columns="kept")
    pd.testing.assert_frame_equal(mine.reset_index(drop=True), alone)  # the same actors, the same runs
    assert len(table) == 3 * len(alone)  # each with its two averages, which differ from it
    for _, group in table.groupby(["check", table["source"].str.split(",").str[0]]):
        assert list(group["source"].str.split(", ").str[-1]) == [group["source"].iloc[0], "average 0.9",
                                                                 "average 0.99"]  # fmt: skip
        assert group["validation_return"].nunique() == 3
    killed_then_resumed(config, tmp_path / "cut", monkeypatch, at_episode=4)  # checkpoint at 3
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "cut" / "validation.csv"), table)
    kept = DDPGPolicy.load(tmp_path / "whole" / "ddpg_policy.pt")
    resumed = DDPGPolicy.load(tmp_path / "cut" / "ddpg_policy.pt")
    assert all(np.array_equal(a, b) for a, b in zip(resumed.weights, kept.weights, strict=True))


def test_keep_within_ranks_the_near_best_by_return():
    rows = [{"check": 1, "validation_successes": 56, "validation_return": -0.36},
            {"check": 2, "validation_successes": 55, "validation_return": -0.34},
            {"check": 3, "validation_successes": 54, "validation_return": -0.33},
            {"check": 4, "validation_successes": 55, "validation_return": -0.34}]  # fmt: skip
    assert keep.kept_row(rows)["check"] == 1  # the most successes first
    assert keep.kept_row(rows, within=1)["check"] == 2  # the better return, then the earlier check
    assert keep.kept_row(rows, within=2)["check"] == 3
    assert keep.kept_row(rows[:1], within=5)["check"] == 1


def test_keep_keys_are_checked():
    bad_values = ({"keep": "best"}, {"keep_per_road": 0}, {"validation_starts": 101},
                  {"keep_within": -1}, {"validation_speeds": (20.0, 10.0)},
                  {"validation_speeds": (0.0, 10.0)}, {"actor_averages": (1.0,)},
                  {"actor_averages": (0.0,)}, {"actor_averages": (0.99,)})  # fmt: skip
    for bad in bad_values:
        with pytest.raises(InputError, match=next(iter(bad))):
            DDPGConfig(**bad)
    with pytest.raises(InputError, match="keep"):
        DDPGConfig(keep="validation", greedy_roads="every")
