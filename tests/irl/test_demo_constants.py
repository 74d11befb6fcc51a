"""irl.demo_constants: b_c, d* and the cruise share measured from real SUMO demonstrations, used by the
hinges, and carried by `[girl] constants = "demos"` into girl.json."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from irl.demo_constants import demo_constants, measured_constants
from irl.reward import Reward
from irl.reward_config import DEFAULT_REWARD_CONFIG, RewardConfig
from irl.reward_fit import GirlSettings, fit_reward
from irl.reward_terms import TERMS, State
from sumo_net import RolloutPool
from sumo_net.errors import InputError
from sumo_net.metrics import cruise_ratio, peak_braking, stop_distance
from sumo_net.ranges import KMH
from tests.helpers import apprentice_here, make_set

RULES = ["stop", "comfort_over_b_c", "overspeed_linear", "anticipation_linear"]


@pytest.fixture(scope="module")
def styles():
    """20 SUMO demonstrations (4 bad) of the conservative and the aggressive styles, shipped road."""
    with RolloutPool(workers=0) as pool:
        return {s: make_set(pool, s, episodes=20, bad=4, seed=1) for s in ("conservative", "aggressive")}


def test_the_constants_are_measured_over_the_good_stopped_episodes(styles):
    """b_c and k their medians, d* their mean (the rests are symmetric and flat)."""
    demos = styles["aggressive"]
    table = demos.episode_table()
    good = [t for t, (_, row) in zip(demos.trajectories(), table.iterrows(), strict=True)
            if row["label"] == "good" and row["outcome"] == "stopped"]  # fmt: skip
    assert 0 < len(good) < demos.n_episodes
    c = demo_constants(demos, "demos")
    assert c.comfortable_decel == np.median([peak_braking(t) for t in good])
    assert c.d_star == pytest.approx(np.mean([stop_distance(t) for t in good]), abs=1e-12)
    assert c.cruise_share == np.median([cruise_ratio(t) for t in good])
    assert (c.sigma_v, c.sigma_d, c.g) == (2.0, 10.0, DEFAULT_REWARD_CONFIG.g)  # the others kept
    assert demo_constants(demos) is DEFAULT_REWARD_CONFIG  # fixed: the normal driver's


def test_the_measured_constants_tell_the_styles_apart(styles):
    """SUMO's aggressive driver plans with decel 3.8 m/s² and speedFactor 1.03, the conservative one
    with 1.8 and 0.90 (sumo_net/build.py STYLE_PRESETS)."""
    calm, bold = (demo_constants(styles[s], "demos") for s in ("conservative", "aggressive"))
    assert calm.comfortable_decel < 2.5 < bold.comfortable_decel
    assert calm.cruise_share < 1.0 < bold.cruise_share
    assert bold.d_star < calm.d_star
    assert bold.stop_headway < calm.stop_headway  # IDM's tau 0.8 s and 1.6 s


def test_the_headway_is_the_tau_of_the_curve_the_approach_follows():
    """An approach that cruises, then follows the headway curve at τ = 0.7 s to rest: `stop_headway`
    measures 0.7 s; braking at b_c all the way (`stop_demand`'s bound) measures about 0."""
    from irl.demo_constants import stop_headway
    from irl.reward_terms import headway_speed

    c = replace(DEFAULT_REWARD_CONFIG, comfortable_decel=3.0, d_star=0.0, stop_headway=0.7)
    for tau in (0.7, 0.0):
        x = np.concatenate([np.linspace(120.0, 60.0, 30), np.geomspace(40.0, 0.02, 80), [0.0]])
        v = np.minimum(headway_speed(State(d_stop=x), replace(c, stop_headway=tau)), 15.0)
        v[-1] = 0.05
        a = np.concatenate([[0.0], np.diff(v)])  # < 0 once braking; every braking point is on the curve
        episode = {"d_stop": x, "v": v, "a": a}
        assert stop_headway(episode, c.comfortable_decel) == pytest.approx(tau, abs=1e-9)


def test_the_headway_is_read_from_the_last_onset_of_firm_braking():
    """A start above the limit brakes to it at once (firm), then eases off without a ≥ 0 to the stop's
    approach on the curve at τ = 0.7 s: τ is the approach's, not that of the whole 400 m."""
    from irl.demo_constants import stop_headway
    from irl.reward_terms import headway_speed

    c = replace(DEFAULT_REWARD_CONFIG, comfortable_decel=3.0, d_star=0.0, stop_headway=0.7)
    x = np.concatenate([np.linspace(400.0, 60.0, 120), np.geomspace(40.0, 0.02, 80), [0.0]])
    v_h, ease = headway_speed(State(d_stop=x), c), 15.0 - 1e-3 * (400.0 - x)  # (201,) m/s
    v = np.minimum(v_h, ease)
    v[:3], v[-1] = (19.0, 17.0, 15.0), 0.05  # from a start above the limit
    a = np.where(v_h < ease, -3.0 * v / (v + 3.0 * 0.7), -0.05)  # the curve's a = b_c v/(v + b_c τ)
    a[:3] = -2.5  # braking firmly to the limit, then easing off: a < 0 all along
    episode = {"d_stop": x, "v": v, "a": a}
    assert stop_headway(episode, c.comfortable_decel) == pytest.approx(0.7, abs=1e-9)


def test_bad_constants_are_refused():
    with pytest.raises(InputError, match="constants must be one of fixed, demos, got 'median'"):
        GirlSettings(constants="median")
    with pytest.raises(InputError, match="no good stopped episode"):
        measured_constants([])
    with pytest.raises(InputError, match="cruise_share must be positive"):
        RewardConfig(cruise_share=0.0)


def test_the_hinges_bound_the_speed_by_the_cruise_share():
    v_lim, k = 60 * KMH, 0.9
    c = RewardConfig(cruise_share=k)
    over = TERMS["overspeed_linear"].value
    assert over(State(v=k * v_lim, v_lim=v_lim), c) == 0.0
    assert over(State(v=v_lim, v_lim=v_lim), c) == pytest.approx(-(1.0 - k))
    assert TERMS["overspeed"].value(State(v=v_lim, v_lim=v_lim), c) == pytest.approx(-((1 - k) ** 2))
    assert over(State(v=v_lim, v_lim=v_lim), DEFAULT_REWARD_CONFIG) == 0.0  # k = 1: the limit
    ahead = {"v_lim": v_lim, "v_lim_next": 30 * KMH, "d_lim_next": 100.0}
    v_safe = math.sqrt((k * 30 * KMH) ** 2 + 2 * c.comfortable_decel * 100.0)
    assert TERMS["anticipation_linear"].value(State(v=v_safe, **ahead), c) == 0.0
    assert TERMS["anticipation_linear"].value(State(v=v_safe + 1.0, **ahead), c) == pytest.approx(
        -1.0 / v_lim
    )


def test_girl_json_carries_the_measured_constants_to_the_reward(styles, tmp_path):
    path = tmp_path / "demos.csv"
    styles["conservative"].save(path)
    settings = GirlSettings(RULES, "demos", bootstrap=0, constants="demos")
    summary = fit_reward(path, None, settings, workers=0)
    measured = demo_constants(styles["conservative"], "demos")
    assert summary["reward_config"] == measured.as_dict() and summary["constants"] == "demos"
    (tmp_path / "girl.json").write_text(json.dumps(summary))
    assert Reward.from_girl(tmp_path / "girl.json").config == measured
    fixed = fit_reward(path, None, GirlSettings(RULES, "demos", bootstrap=0), workers=0)
    assert fixed["reward_config"] == DEFAULT_REWARD_CONFIG.as_dict()
    assert fixed["weights"] != summary["weights"]  # the features, and with them ω, moved


def test_an_unknown_constants_key_value_is_refused_before_any_stage(tmp_path):
    config = tmp_path / "bad.toml"
    config.write_text('[girl]\nconstants = "median"\n')
    result = apprentice_here("train", "girl", "--config", config, "--run", tmp_path / "run")
    assert result.returncode == 2 and not (tmp_path / "run").exists()
    assert "[girl]: constants must be one of fixed, demos, got 'median'" in result.stderr


def test_weighted_constants():
    """`constants_of` with weights: b_c and k the smallest value whose cumulative weight reaches half,
    d* the weighted mean (multi-intent GIRL's responsibilities); zero weight drops an episode."""
    from irl.demo_constants import constants_of

    values = np.array([[1.5, 1.0, 0.90], [2.5, 3.0, 1.00], [3.5, 2.0, 0.95]])
    config = constants_of(values, np.array([0.0, 1.0, 1.0]))
    assert (config.comfortable_decel, config.d_star, config.cruise_share) == (2.5, 2.5, 0.95)
    config = constants_of(values, np.array([3.0, 1.0, 1.0]))
    assert (config.comfortable_decel, config.cruise_share) == (1.5, 0.90)
    assert config.d_star == pytest.approx((3.0 + 3.0 + 2.0) / 5.0)
    assert constants_of(values, np.zeros(3)) == constants_of(values)  # no weight left: unweighted
    assert constants_of(values) == constants_of(values, np.ones(3))
