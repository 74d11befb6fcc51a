"""The expert's policy by maximum likelihood on demonstrations, and the paper's check of it.

θ_E and σ maximise the likelihood of the recorded pedals under pedal ~ N(θᵀφ(s), σ²) (section IV-B).
Recorded pedals are clipped to [-1, 1] by the inverse dynamics, so values at ±1 are censored
observations: the fit maximises the censored (Tobit) likelihood, which is the Gaussian one when nothing
is clipped. The paper's step 4–5: roll the deterministic θ_Eᵀφ(s) out in the simulator and see whether
the car stops at the sign.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from irl.demos.dataset import DemoSet
from irl.linear_gaussian import fit_linear_gaussian
from irl.policy import LinearGaussianPolicy
from irl.policy_features import DEFAULT_CONFIG, PolicyFeatureConfig, features_from_rows
from sumo_net.rollout import Case, RolloutPool
from sumo_net.trajectory import success

CHECK_SPEEDS_KMH = (30.0, 45.0, 60.0, 70.0)
"""Initial speeds (km/h) of the stop check."""

FIT_ON = ("good", "all")


@dataclass(frozen=True)
class ExpertFit:
    policy: LinearGaussianPolicy
    log_likelihood: float
    r2: float
    rows: int
    episodes: int
    censored: int


def fit_expert(
    demos: DemoSet, fit_on: str = "good", features: PolicyFeatureConfig = DEFAULT_CONFIG
) -> ExpertFit:
    """θ_E, σ by (censored) maximum likelihood on the good episodes (`good`) or on all (`all`)."""
    if fit_on not in FIT_ON:
        raise ValueError(f"fit_on must be one of {FIT_ON}")
    rows = demos.rows if fit_on == "all" else demos.rows[demos.rows["label"] == "good"]
    if rows.empty:
        raise ValueError(f"no {fit_on} episodes to fit on")
    fit = fit_linear_gaussian(
        features_from_rows(rows, features), rows["pedal"].to_numpy(), clip=(-1.0, 1.0)
    )
    info = {
        "fit_on": fit_on,
        "log_likelihood": fit.log_likelihood,
        "r2": fit.r2,
        "rows": fit.n,
        "censored": fit.n_censored,
        "episodes": int(rows["episode"].nunique()),
        "demos": demos.meta.get("scenario", ""),
    }
    policy = LinearGaussianPolicy(fit.theta, fit.sigma, features, info=info)
    return ExpertFit(policy, fit.log_likelihood, fit.r2, fit.n, info["episodes"], fit.n_censored)


def stop_check(
    policy: LinearGaussianPolicy,
    pool: RolloutPool,
    scenario: str | None = None,
    speeds_kmh: Sequence[float] = CHECK_SPEEDS_KMH,
) -> pd.DataFrame:
    """Roll the deterministic θᵀφ(s) out from each speed: outcome, stop distance, success, per start."""
    cases = [
        Case(initial_speed=kmh / 3.6, seed=i, scenario=scenario) for i, kmh in enumerate(speeds_kmh)
    ]
    trajectories = pool.run(policy.greedy(), cases)
    records = []
    for kmh, trajectory in zip(speeds_kmh, trajectories, strict=True):
        verdict = success(trajectory)
        records.append(
            {
                "start_kmh": kmh,
                "outcome": trajectory.outcome,
                "stop_m": trajectory.d_final,
                "success": verdict.success,
                "settle_s": verdict.settle_time,
                "overspeed_pct": 100 * verdict.overspeed,
                "peak_abs_a": verdict.peak_abs_acceleration,
                "time_s": float(trajectory["t"][-1]),
            }
        )
    return pd.DataFrame.from_records(records)


def check_passes(table: pd.DataFrame) -> bool:
    return bool(np.all(table["success"]))
