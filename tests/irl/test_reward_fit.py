"""irl.reward_fit: `girl.json` says which weights the data pin, and gives the scale-free residual."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from irl.girl import recover
from irl.girl_inputs import GirlInputs
from irl.reward_fit import (
    PIN_WIDTH,
    GirlSettings,
    bootstrap_refit,
    format_girl,
    girl_summary,
    unpinned,
)
from irl.reward_terms import FEATURE_SETS
from sumo_net import RolloutPool
from tests.helpers import make_set
from tests.irl.lqr import GAMMA, N_EPISODES, TRUE_WEIGHTS, simulate_lqr

SMOOTH = FEATURE_SETS["smooth"]


def _result(n_bootstrap: int = 50):
    scores, features, _ = simulate_lqr(TRUE_WEIGHTS[3], N_EPISODES, seed=10)
    return recover(scores, features, GAMMA, n_bootstrap=n_bootstrap, seed=0), scores, features


def test_wide_intervals_and_dropped_features_are_reported_unpinned():
    result, _, _ = _result()
    assert unpinned(result, SMOOTH) == [
        name
        for name, (low, high) in zip(("stop", "speed", "comfort"), result.intervals, strict=True)
        if high - low > PIN_WIDTH
    ]
    wide = replace(result, intervals=np.array([[0.0, 0.9], [0.1, 0.2], [0.3, 0.35]]), dropped=(2,))
    assert unpinned(wide, SMOOTH) == ["comfort", "stop"]
    assert unpinned(replace(result, intervals=None, dropped=()), SMOOTH) == []


def test_the_summary_carries_the_scale_free_residual_and_warns_for_unpinned_weights():
    result, scores, features = _result()
    inputs = GirlInputs(scores, features, np.ones(scores.shape[:2]))
    wide = replace(result, intervals=np.array([[0.0, 0.9], [0.1, 0.2], [0.3, 0.35]]))
    summary = girl_summary(wide, inputs, GirlSettings(), 0.1)
    assert summary["scale_free_residual"] == result.scale_free_residual
    assert list(summary["scale_free_weights"]) == ["stop", "speed", "comfort"]
    assert summary["unpinned"] == ["stop"]
    text = format_girl(summary)
    assert "scale-free residual" in text and "do not pin the 'stop' weight" in text


def test_the_full_bootstrap_refits_the_expert_on_each_resample_of_real_demonstrations():
    with RolloutPool(workers=0) as pool:
        demos = make_set(pool, "normal", episodes=20, bad=4, seed=3)
    bounds = bootstrap_refit(demos, "smooth", n_bootstrap=3, seed=0)
    assert bounds.shape == (3, 2)
    assert np.all(bounds[:, 0] <= bounds[:, 1]) and np.all((bounds >= 0.0) & (bounds <= 1.0))
    np.testing.assert_array_equal(bounds, bootstrap_refit(demos, "smooth", n_bootstrap=3, seed=0))
