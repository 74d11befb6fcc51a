"""The registry of reward terms: one formula on floats and arrays, the tails, term lists as feature
sets (GIRL's settings, girl.json, the wrapper), and the split between rules and style."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from irl.girl import _split_weights, recover, recover_split, split_residual
from irl.reward import Reward, RewardFeatures
from irl.reward_features import (
    DEFAULT_REWARD_CONFIG,
    episode_features,
    features_of_state,
    reward_features,
    tail_features,
    terms_of,
)
from irl.reward_fit import GirlSettings
from irl.reward_terms import FEATURE_SETS, TERMS, State, check_feature_set
from sumo_net import STATE_FIELDS, StopSignEnv, Trajectory
from sumo_net.env_inputs import STEP_LENGTH
from sumo_net.errors import InputError
from sumo_net.ranges import KMH
from tests.irl.lqr import GAMMA as LQR_GAMMA
from tests.irl.lqr import N_EPISODES, TRUE_WEIGHTS, simulate_lqr

GAMMA = 0.99
ALL = tuple(TERMS)


def random_states(n: int, seed: int = 0) -> np.ndarray:
    """(n, len(STATE_FIELDS)) states over the env's ranges, with limit changes ahead of many."""
    rng = np.random.default_rng(seed)
    columns = {
        "t": rng.uniform(0.0, 60.0, n),
        "v": rng.uniform(0.0, 35.0, n),
        "a": rng.uniform(-10.0, 4.0, n),
        "d_stop": rng.uniform(-2.0, 1000.0, n),
        "v_lim": rng.uniform(30.0, 100.0, n) * KMH,
        "v_lim_next": rng.uniform(30.0, 100.0, n) * KMH,
        "d_lim_next": rng.choice([5.0, 60.0, 300.0, 1000.0], n),
    }
    return np.column_stack([columns[name] for name in STATE_FIELDS])


@pytest.mark.parametrize("name", ALL)
def test_every_term_is_one_formula_on_floats_and_on_arrays(name):
    states = random_states(400, seed=4)
    term = TERMS[name]
    columns = [STATE_FIELDS.index(c) for c in ("v", "a", "d_stop", "v_lim", "v_lim_next", "d_lim_next")]
    vectorised = term.value(State(*(states[:, i] for i in columns)), DEFAULT_REWARD_CONFIG)
    assert vectorised.shape == (400,) and vectorised.dtype == np.float64
    for row, expected in zip(states, vectorised, strict=True):
        scalar = term.value(State(*(float(row[i]) for i in columns)), DEFAULT_REWARD_CONFIG)
        assert type(scalar) is float
        assert scalar == pytest.approx(expected, rel=1e-12, abs=1e-12)
    assert term.unit and term.value.__doc__ and set(term.reads) <= set(STATE_FIELDS)


def test_the_new_terms_by_hand():
    c, v_lim = DEFAULT_REWARD_CONFIG, 60 * KMH
    assert TERMS["overspeed"].value(State(v=v_lim, v_lim=v_lim), c) == 0.0
    assert TERMS["overspeed"].value(State(v=1.1 * v_lim, v_lim=v_lim), c) == pytest.approx(-0.01)
    # 30 km/h in 100 m: v_safe = √(v_next² + 2 b_c d); 1 m/s above it costs (1/v_lim)²
    v_safe = math.sqrt((30 * KMH) ** 2 + 2 * c.comfortable_decel * 100.0)
    ahead = {"v_lim": v_lim, "v_lim_next": 30 * KMH, "d_lim_next": 100.0}
    assert TERMS["anticipation"].value(State(v=v_safe - 0.1, **ahead), c) == 0.0
    assert TERMS["anticipation"].value(State(v=v_safe + 1.0, **ahead), c) == pytest.approx(
        -((1.0 / v_lim) ** 2)
    )
    # the braking demand v²/(2 (d − d*)) equals b_c exactly at v_stop = √(2 b_c (d − d*))
    v_stop = math.sqrt(2 * c.comfortable_decel * (50.0 - c.d_star))
    assert TERMS["stop_demand"].value(State(v=v_stop, d_stop=50.0, v_lim=v_lim), c) == 0.0
    past = TERMS["stop_demand"].value(State(v=10.0, d_stop=1.0, v_lim=v_lim), c)
    assert past == pytest.approx(-((10.0 / v_lim) ** 2))  # at the line: bounded, all of v is excess
    assert TERMS["progress"].value(State(v=v_lim / 2, v_lim=v_lim), c) == 0.5
    assert TERMS["progress"].value(State(v=2 * v_lim, v_lim=v_lim), c) == 1.0


def test_the_linear_hinges_are_exact_penalties():
    """The linear hinge's slope just above its bound is 1/v_lim, the squared hinge's is 0 there: the
    linear one is the paper's eq. 11 per unit of the limit, and its square is the squared hinge."""
    c, v_lim = DEFAULT_REWARD_CONFIG, 60 * KMH
    v = np.array([0.5, 1.0, 1.001, 1.1, 1.5]) * v_lim
    linear = TERMS["overspeed_linear"].value(State(v=v, v_lim=np.full(5, v_lim)), c)
    np.testing.assert_allclose(linear, [0.0, 0.0, -0.001, -0.1, -0.5], atol=1e-12)
    paper = TERMS["paper_speed"].value(State(v=v, v_lim=np.full(5, v_lim)), c)
    np.testing.assert_allclose(linear, paper / v_lim, atol=1e-12)
    squared = TERMS["overspeed"].value(State(v=v, v_lim=np.full(5, v_lim)), c)
    np.testing.assert_allclose(squared, -(linear**2), atol=1e-12)
    assert -linear[2] / 0.001 == pytest.approx(1.0) and -squared[2] / 0.001 < 0.01
    ahead = {"v_lim": v_lim, "v_lim_next": 30 * KMH, "d_lim_next": 100.0}
    v_safe = math.sqrt((30 * KMH) ** 2 + 2 * c.comfortable_decel * 100.0)
    assert TERMS["anticipation_linear"].value(State(v=v_safe - 0.1, **ahead), c) == 0.0
    assert TERMS["anticipation_linear"].value(State(v=v_safe + 1.0, **ahead), c) == pytest.approx(
        -1.0 / v_lim
    )
    squared = TERMS["anticipation"].value(State(v=v_safe + 1.0, **ahead), c)
    assert squared == pytest.approx(-((1.0 / v_lim) ** 2))


def test_the_braking_basis_by_hand():
    """Each basis term is −(−a − b_k)₊/g: zero up to b_k of braking, then 1/g per m/s² beyond it; the
    throttle is free. By the braking cost of docs/reward.md#the-braking-basis, a hinge adds the step
    f'(b) b − f(b) = ω_k b_k / g from b_k on, so the optimum brakes at b_k for any weight above
    ω_stop g / (2 b_k)."""
    c = DEFAULT_REWARD_CONFIG
    a = np.array([2.0, 0.0, -1.0, -1.5, -2.0, -2.5, -3.0, -3.5, -5.0])
    expected = {
        ("braking_over_1_5", 1.5): [0, 0, 0, 0, -0.5, -1.0, -1.5, -2.0, -3.5],
        ("braking_over_2_5", 2.5): [0, 0, 0, 0, 0, 0, -0.5, -1.0, -2.5],
        ("braking_over_3_5", 3.5): [0, 0, 0, 0, 0, 0, 0, 0, -1.5],
    }
    for (name, b_k), values in expected.items():
        np.testing.assert_allclose(TERMS[name].value(State(a=a), c), np.array(values) / c.g, atol=1e-12)
        assert TERMS[name].value(State(a=-6.0), c) == pytest.approx(-(6.0 - b_k) / c.g)
    a_g = a / c.g
    np.testing.assert_allclose(TERMS["throttle"].value(State(a=a), c), -(np.maximum(0.0, a_g) ** 2))
    np.testing.assert_allclose(
        TERMS["throttle"].value(State(a=a), c) + TERMS["braking"].value(State(a=a), c),
        TERMS["comfort"].value(State(a=a), c),
    )
    # the cost of braking from v at a constant b: ω_stop v/(2b) of lost time + (v/b) ω_k (b − b_k)₊/g
    v, w_stop, w_k, b_k = 20.0, 0.002, 0.01, 2.5
    assert w_k > w_stop * c.g / (2 * b_k)
    b = np.linspace(0.5, 6.0, 1101)
    cost = w_stop * v / (2 * b) + (v / b) * w_k * np.maximum(0.0, b - b_k) / c.g
    assert b[np.argmin(cost)] == pytest.approx(b_k, abs=0.01)


def test_comfort_over_b_c_by_hand():
    """`comfort_over_b_c` is comfort's throttle half plus braking squared beyond b_c; its `_linear`
    twin the throttle half plus the hinge at b_c. The least cost of braking from v at a constant b,
    ω_stop v/(2b) of lost time plus (v/b) f(b), sits at b* = √(b_c² + g² ω_stop/(2ω)) for the squared
    one (f'b − f = ω (b² − b_c²)/g²) and at b_c for the linear one; comfort's is g √(ω_stop/(2ω))."""
    c = DEFAULT_REWARD_CONFIG
    b_c = c.comfortable_decel
    a = np.array([2.0, 0.5, 0.0, -1.0, -b_c, -3.0, -5.0])
    throttle = -(np.maximum(0.0, a / c.g) ** 2)
    beyond = np.maximum(0.0, -a - b_c) / c.g
    squared = TERMS["comfort_over_b_c"].value(State(a=a), c)
    np.testing.assert_allclose(squared, throttle - beyond**2, atol=1e-15)
    np.testing.assert_allclose(TERMS["comfort_over_b_c_linear"].value(State(a=a), c), throttle - beyond)
    assert squared[3] == squared[4] == 0.0  # braking up to b_c is free
    assert TERMS["comfort_over_b_c"].value(State(a=-4.0), c) == pytest.approx(-((1.5 / c.g) ** 2))
    v, w_stop, w = 20.0, 0.002, 0.09
    b = np.linspace(0.5, 6.0, 5501)
    per_step = {  # the terms' own cost of braking at b (the throttle half is 0)
        name: -w * TERMS[name].value(State(a=-b), c)
        for name in ("comfort_over_b_c", "comfort_over_b_c_linear", "comfort")
    }
    expected = {
        "comfort_over_b_c": np.sqrt(b_c**2 + c.g**2 * w_stop / (2 * w)),
        "comfort_over_b_c_linear": b_c,
        "comfort": c.g * np.sqrt(w_stop / (2 * w)),
    }
    for name, f in per_step.items():
        cost = w_stop * v / (2 * b) + (v / b) * f
        assert b[np.argmin(cost)] == pytest.approx(expected[name], abs=0.01), name


def test_stop_linear_by_hand():
    """`stop_linear` is ϕ1 with the distance part a Laplace kink: 0 at μ, −1 far off and after a sign
    run, exp(−|d − d*|/σ_d) − 1 at rest."""
    c = DEFAULT_REWARD_CONFIG
    value = TERMS["stop_linear"].value
    assert value(State(v=0.0, d_stop=c.d_star), c) == 0.0
    assert value(State(v=0.0, d_stop=c.d_star + 3.0), c) == pytest.approx(np.exp(-0.3) - 1.0)
    v, d = np.array([1.0, 0.0, 30.0]), np.array([c.d_star - 1.0, c.d_star + 5.0, 400.0])
    np.testing.assert_allclose(
        value(State(v=v, d_stop=d), c),
        np.exp(-0.5 * (v / c.sigma_v) ** 2 - abs(d - c.d_star) / c.sigma_d) - 1.0,
    )
    assert value(State(v=30.0, d_stop=400.0), c) == pytest.approx(-1.0)
    assert TERMS["stop_linear"].ran_stop == TERMS["stop"].ran_stop == -1.0


@pytest.mark.parametrize("name, offset_m", [("stop", 100.0 * 0.005 / 1.5), ("stop_linear", 0.0)])
def test_where_the_stop_terms_rest_under_the_time_cost(name, offset_m):
    """Coming to rest δ before d* saves δ/(v Δt) steps of the −1 time cost at cruise v and pays
    ϕ(v = 0, d* + δ)/(1 − γ) for ever after: the Gaussian's flat bottom rests σ_d² (1 − γ)/(v Δt)
    short (0.33 m at 15 m/s), the Laplace kink exactly at d*."""
    c, gamma, v = DEFAULT_REWARD_CONFIG, 0.995, 15.0
    delta = np.linspace(-1.0, 1.0, 2001)
    rest = TERMS[name].value(State(v=np.zeros_like(delta), d_stop=c.d_star + delta), c)
    cost = -rest / (1.0 - gamma) - delta / (v * STEP_LENGTH)
    assert delta[np.argmin(cost)] == pytest.approx(offset_m, abs=0.002)


def test_stop_headway_linear_by_hand():
    """v_h = −b τ + √((b τ + v_r)² + 2 b (d − d*)₊): v_r at d* and after it, `stop_demand`'s
    √(2 b (d − d*)) at τ = 0 (up to v_r), and along it the deceleration b v/(v + b τ); the term is 0
    on or below v_h and −(v − v_h)/v_lim above."""
    from irl.reward_terms import headway_speed
    from sumo_net.env import REST_SPEED

    c = replace(DEFAULT_REWARD_CONFIG, comfortable_decel=2.0, d_star=2.0, stop_headway=1.0)
    x = np.array([0.0, 0.5, 2.0, 10.0, 50.0])
    v_h = headway_speed(State(d_stop=c.d_star + x), c)
    np.testing.assert_allclose(v_h, np.sqrt((2.0 + REST_SPEED) ** 2 + 4.0 * x) - 2.0)
    assert headway_speed(State(v=0.0, d_stop=c.d_star), c) == pytest.approx(REST_SPEED)
    assert headway_speed(State(v=0.0, d_stop=0.0), c) == pytest.approx(REST_SPEED)
    no_headway = headway_speed(State(d_stop=c.d_star + x), replace(c, stop_headway=0.0))
    np.testing.assert_allclose(no_headway, np.sqrt(REST_SPEED**2 + 4.0 * x))
    dx = 1e-6  # along the curve a = v dv/dx
    slope = (headway_speed(State(d_stop=c.d_star + x[1:] + dx), c) - v_h[1:]) / dx
    np.testing.assert_allclose(v_h[1:] * slope, 2.0 * v_h[1:] / (v_h[1:] + 2.0), rtol=1e-4)
    value = TERMS["stop_headway_linear"].value
    v = v_h + np.array([-1.0, 0.0, 0.5, 2.0, 3.0])
    expected = -np.maximum(0.0, v - v_h) / 20.0
    np.testing.assert_allclose(value(State(v=v, d_stop=c.d_star + x, v_lim=20.0), c), expected)
    assert value(State(v=float(v[3]), d_stop=12.0, v_lim=20.0), c) == pytest.approx(-0.1)


def test_braking_over_b_c_is_the_linear_comfort_braking_half():
    c = replace(DEFAULT_REWARD_CONFIG, comfortable_decel=1.8)
    a = np.array([1.0, 0.0, -1.8, -2.8, -6.0])
    np.testing.assert_allclose(
        TERMS["braking_over_b_c"].value(State(a=a), c), -np.maximum(0.0, -a - 1.8) / c.g
    )
    np.testing.assert_allclose(
        TERMS["comfort_over_b_c_linear"].value(State(a=a), c),
        TERMS["throttle"].value(State(a=a), c) + TERMS["braking_over_b_c"].value(State(a=a), c),
    )


def test_the_named_sets_keep_their_terms():
    assert FEATURE_SETS == {
        "paper": ("stop", "paper_speed", "paper_comfort"),
        "smooth": ("stop", "speed", "comfort"),
        "braking": ("stop", "speed", "braking"),
    }
    assert terms_of(["stop", "overspeed"]) == ("stop", "overspeed")


@pytest.mark.parametrize(
    "spec, message",
    [
        (("stop", "shiny"), "'shiny'"),
        ("shiny", "'shiny'"),
        ((), "one or more"),
        (("stop", "stop"), "each term once"),
    ],
)
def test_a_bad_feature_set_is_refused_naming_it(spec, message):
    with pytest.raises(InputError, match=message):
        check_feature_set(spec)
    with pytest.raises(InputError, match=message):
        Reward(np.ones(max(len(spec), 1)), spec)
    with pytest.raises(InputError, match=message):
        GirlSettings(features=spec)


def test_a_term_that_reads_the_next_limit_needs_it():
    with pytest.raises(ValueError, match="v_lim_next"):
        features_of_state(("stop", "anticipation"), 10.0, 0.0, 100.0, 15.0)
    with pytest.raises(ValueError, match="d_lim_next"):
        reward_features(("anticipation",), {"v": [1.0], "a": [0.0], "v_lim": [1.0], "v_lim_next": [1.0]})
    assert len(features_of_state(("stop", "anticipation"), 10.0, 0.0, 100.0, 15.0, v_lim_next=8.0,
                                 d_lim_next=50.0)) == 2  # fmt: skip


def test_the_tail_holds_for_every_term():
    """stopped: γ ϕ(s_T) + γ²/(1 − γ) ϕ(s_T at rest); ran_stop: ϕ_abs −1 for the stop terms, 0 for
    the others."""
    final = dict(zip(STATE_FIELDS, random_states(1, seed=7)[0], strict=True))
    final.update(v=0.05, a=-2.0, d_stop=20.0, v_lim_next=30 * KMH, d_lim_next=50.0)
    terminal = reward_features(ALL, {k: [x] for k, x in final.items()})[0]
    at_rest = reward_features(ALL, {k: [x] for k, x in {**final, "v": 0.0, "a": 0.0}.items()})[0]
    stops = [ALL.index(name) for name in ("stop", "stop_linear")]
    assert np.all(at_rest[stops] < 0.0)
    assert np.all(np.delete(at_rest, stops) == 0.0)  # at rest only the stop terms are ≠ 0
    scale = GAMMA**2 / (1 - GAMMA)
    np.testing.assert_allclose(
        tail_features(ALL, "stopped", final, GAMMA), GAMMA * terminal + scale * at_rest
    )
    ran = np.array([-1.0 if name in ("stop", "stop_linear") else 0.0 for name in ALL])
    np.testing.assert_allclose(
        tail_features(ALL, "ran_stop", final, GAMMA), GAMMA * terminal + scale * ran
    )
    assert np.all(tail_features(ALL, "timeout", final, GAMMA) == 0.0)


def test_a_reward_on_a_term_list_round_trips_through_girl_json(tmp_path):
    terms = ("stop", "speed", "comfort", "overspeed", "anticipation")
    reward = Reward(np.array([0.1, 0.0, 0.6, 0.2, 0.1]), terms)
    path = tmp_path / "girl.json"
    path.write_text(json.dumps(reward.as_dict()))
    back = Reward.from_girl(path)
    assert back.terms == terms and back.feature_set == terms
    np.testing.assert_array_equal(back.weights, reward.weights)
    assert json.loads(path.read_text())["weights"]["anticipation"] == 0.1
    smooth = Reward(np.array([0.2, 0.3, 0.5]), "smooth")
    path.write_text(json.dumps(smooth.as_dict()))
    assert Reward.from_girl(path).feature_set == "smooth"
    with pytest.raises(InputError, match="needs 5 weights"):
        Reward(np.ones(3), terms)


def test_the_wrapper_reports_each_term_by_name_and_the_returns_match(limit_drop_scenario):
    terms = ("stop", "comfort", "overspeed", "anticipation", "stop_demand", "progress")
    env = StopSignEnv(limit_drop_scenario.folder)
    try:
        wrapper = RewardFeatures(env, feature_set=terms, gamma=GAMMA)
        _, info = wrapper.reset(seed=0, options={"initial_speed": 60 * KMH})
        states, reported = [info["state"]], []
        while True:
            _, _, terminated, truncated, info = wrapper.step(np.array([0.6], dtype=np.float32))
            states.append(info["state"])
            reported.append(info["reward_features"])
            if terminated or truncated:
                break
    finally:
        env.close()
    assert all(list(r) == list(terms) for r in reported) and list(info["tail"]) == list(terms)
    rows = np.array([[s[f] for f in STATE_FIELDS] for s in states])
    trajectory = Trajectory(rows, np.full(len(reported), 0.6), info["outcome"], info["d_final"])
    expected = episode_features(terms, trajectory, GAMMA)
    np.testing.assert_allclose([list(r.values()) for r in reported], expected, rtol=1e-12, atol=1e-12)
    assert np.min(expected[:-1, terms.index("anticipation")]) < 0.0  # full throttle into the drop


# -- the split between rules and style ----------------------------------------------------------


def test_the_split_solves_a_hand_built_jacobian():
    """J_r w_r = (2, −1); the style columns (−1, 0) and (0, 1) cancel it with ω_s = (2, 1): the
    weights (1, 2, 1) / 4 and residual 0. A style column that points along J_r w_r gets 0."""
    jac = np.array([[2.0, -1.0, 0.0, 1.0], [-1.0, 0.0, 1.0, 0.0]])
    fixed = np.array([1.0, np.nan, np.nan, np.nan])
    weights = _split_weights(jac, fixed, np.ones(4, dtype=bool))
    np.testing.assert_allclose(weights, [0.25, 0.5, 0.25, 0.0], atol=1e-12)
    is_rule = ~np.isnan(fixed)
    assert split_residual(jac, weights, is_rule) == pytest.approx(0.0, abs=1e-12)
    # only a style column along J_r w_r: nothing helps, ω_s = 0 and the residual is 1
    alone = _split_weights(jac[:, [0, 3]], fixed[[0, 3]], np.ones(2, dtype=bool))
    np.testing.assert_array_equal(alone, [1.0, 0.0])
    assert split_residual(jac[:, [0, 3]], alone, is_rule[[0, 3]]) == pytest.approx(1.0)
    assert split_residual(jac, 3.0 * weights + 0.01, is_rule) == pytest.approx(
        split_residual(jac, weights + 0.01 / 3.0, is_rule)
    )  # free of the weights' scale


def test_the_split_recovers_the_lqr_weights_with_one_fixed():
    """On the LQR expert of ω* = (0.2, 0.3, 0.5), fixing ω_1 at 0.2 recovers the others by NNLS."""
    omega = TRUE_WEIGHTS[3]
    scores, features, _ = simulate_lqr(omega, N_EPISODES, seed=0)
    result = recover_split(scores, features, LQR_GAMMA, {0: 0.2}, n_bootstrap=20, seed=0)
    assert np.linalg.norm(result.weights - omega) < 0.05
    assert result.weights.sum() == pytest.approx(1.0)
    assert result.scale_free_residual < 0.1 and result.intervals.shape == (3, 2)
    simplex = recover(scores, features, LQR_GAMMA)
    np.testing.assert_allclose(result.jacobian, simplex.jacobian)


def test_the_split_refuses_rules_that_cannot_set_the_scale():
    omega = TRUE_WEIGHTS[2]
    scores, features, _ = simulate_lqr(omega, 200, seed=1)
    idle = np.concatenate([features, np.zeros((*features.shape[:2], 1))], axis=2)
    with pytest.raises(ValueError, match="cannot set the scale"):
        recover_split(scores, idle, LQR_GAMMA, {2: 1.0})
    with pytest.raises(ValueError, match="positive"):
        recover_split(scores, features, LQR_GAMMA, {0: 0.0})
    with pytest.raises(ValueError, match="style columns"):
        recover_split(scores, features, LQR_GAMMA, {0: 1.0, 1: 1.0})


def test_girl_settings_check_the_rules():
    settings = GirlSettings(
        features=["stop", "speed", "overspeed"], rules={"stop": 1.0, "overspeed": 20}
    )
    assert settings.features == ("stop", "speed", "overspeed")
    assert settings.rule_columns() == {0: 1.0, 2: 20.0}
    with pytest.raises(InputError, match="'anticipation' is not a term"):
        GirlSettings(rules={"anticipation": 1.0})
    with pytest.raises(InputError, match="positive number"):
        GirlSettings(rules={"stop": -1.0})
    with pytest.raises(InputError, match="every term"):
        GirlSettings(features=["stop", "speed"], rules={"stop": 1.0, "speed": 1.0})
    with pytest.raises(InputError, match='parameters = "last_layer"'):
        GirlSettings(rules={"stop": 1.0}, parameters="all")  # the split solves on dense scores


def test_the_commands_refuse_an_unknown_term_in_one_line(tmp_path, capsys):
    from apprentice.cli.main import main

    out = tmp_path / "terms.png"
    assert main(["irl", "features", "--plot", str(out), "--feature-set", "stop,shiny"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'shiny'" in err[0] and not out.exists()
    demos = tmp_path / "demos.csv"
    args = ["irl", "fit", "--demos", str(demos), "--out", str(tmp_path / "girl.json")]
    assert main([*args, "--features", "stop,speed", "--rules", "stop=x"]) == 2
    assert "term=weight" in capsys.readouterr().err
    assert main(["irl", "features", "--plot", str(out), "--feature-set", "stop,anticipation"]) == 0
    assert out.stat().st_size > 10_000


def test_a_split_girl_json_round_trips_into_the_reward(tmp_path):
    """girl.json of a split (on LQR arrays named as terms): weights by term, the terms, the rules, the
    objective and the split's residual; `Reward.from_girl` reads back the same reward."""
    from irl.girl_inputs import GirlInputs
    from irl.reward_fit import fit_girl, format_girl, girl_summary

    scores, features, _ = simulate_lqr(TRUE_WEIGHTS[3], 300, seed=2)
    settings = GirlSettings(features=["stop", "comfort", "overspeed"], rules={"stop": 0.2})
    inputs = GirlInputs(scores, features, np.ones(scores.shape[:2]))
    result = fit_girl(inputs, LQR_GAMMA, 0, 0, settings.rule_columns())
    summary = girl_summary(result, inputs, settings, 0.1)
    assert summary["terms"] == ["stop", "comfort", "overspeed"] and summary["rules"] == {"stop": 0.2}
    assert summary["objective"].startswith("split") and summary["paper_weights"] is None
    assert summary["scale_free_residual"] == result.scale_free_residual
    assert "‖J_r w_r + J_s ω_s‖" in format_girl(summary)
    path = tmp_path / "girl.json"
    path.write_text(json.dumps(summary))
    reward = Reward.from_girl(path)
    assert reward.terms == ("stop", "comfort", "overspeed")
    np.testing.assert_array_equal(reward.weights, result.weights)
