"""Which reward features make the SUMO demonstrator stationary? GIRL's scale-free residual per candidate.

For each candidate (ϕ1 the stop bump of every set, ϕ2 and ϕ3 varied), GIRL's Jacobian at θ_E on the
shipped road's demonstrations (configs/shipped.toml's: 150 episodes, `demos` gradients) and on 250 fresh
rollouts of θ_E from 5 start speeds with a baseline each (`rollouts`), and the scale-free residual min
‖Ĵω‖ over the simplex on unit-norm columns (`irl.girl.GirlResult.scale_free_residual`: 0 when some ω
makes θ_E exactly stationary, 1 when none beats one feature). A reward learner can only be as good as its
features are here. Writes bench/feature_screen.md.

    python bench/feature_screen.py [--run runs/shipped]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from irl.reward_features import features_of_state, state_columns, terminal_tail
from irl.reward_terms import ran_stop_features
from sumo_net.dynamics import G

HERE = Path(__file__).resolve().parent


def _stop(v, d):
    """ϕ1, the stop bump every set shares (`irl.reward_features`, its default constants)."""
    return features_of_state("smooth", v, 0.0 * v, d, 1.0 + 0.0 * v)[0]


CANDIDATES: dict[str, tuple[str, Callable, str, Callable]] = {
    "smooth (default)": (
        "−(v/v_lim)⁸",
        lambda v, vl: -((v / vl) ** 8),
        "−(a/g)²",
        lambda a: -((a / G) ** 2),
    ),
    "smooth, p 4 (the earlier default)": (
        "−(v/v_lim)⁴",
        lambda v, vl: -((v / vl) ** 4),
        "−(a/g)²",
        lambda a: -((a / G) ** 2),
    ),
    "paper hinges": (
        "min(0, v_lim − v)",
        lambda v, vl: np.minimum(0.0, vl - v),
        "min(0, 0.5 g − abs(a))",
        lambda a: np.minimum(0.0, 0.5 * G - np.abs(a)),
    ),
    "track the limit": (
        "−(v/v_lim − 1)²",
        lambda v, vl: -((v / vl - 1.0) ** 2),
        "−(a/g)²",
        lambda a: -((a / G) ** 2),
    ),
    "IDM free-road term²": (
        "−(1 − (v/v_lim)⁴)²",
        lambda v, vl: -((1.0 - (v / vl) ** 4) ** 2),
        "−(a/g)²",
        lambda a: -((a / G) ** 2),
    ),
    "progress": ("v/v_lim", lambda v, vl: v / vl, "−(a/g)²", lambda a: -((a / G) ** 2)),
    "smooth, braking only": (
        "−(v/v_lim)⁸",
        lambda v, vl: -((v / vl) ** 8),
        "−(min(0, a)/g)²",
        lambda a: -((np.minimum(0.0, a) / G) ** 2),
    ),
    "smooth, abs(a)": (
        "−(v/v_lim)⁸",
        lambda v, vl: -((v / vl) ** 8),
        "−abs(a)/g",
        lambda a: -np.abs(a) / G,
    ),
}
"""name → (ϕ2's formula, ϕ2(v m/s, v_lim m/s), ϕ3's formula, ϕ3(a m/s²))."""


def episode_features(trajectory, speed, comfort, gamma: float) -> np.ndarray:
    """(T, 3) features of the action steps, the project's terminal tail in the last row
    (`irl.reward_features.terminal_tail`): s_T once, then at rest ϕ(v = 0, a = 0), or (−1, 0, 0) after
    running the sign."""
    v, a, d, vl, _, _ = state_columns(trajectory)
    features = np.column_stack([_stop(v, d), speed(v, vl), comfort(a)])
    if trajectory.outcome == "ran_stop":
        absorbing = ran_stop_features(("stop", "speed", "comfort"))
    else:  # at rest a candidate's ϕ2, ϕ3 need not be 0 (tracking the limit: −1)
        absorbing = np.array([_stop(0.0, d[-1]), speed(0.0, 1.0), comfort(0.0)])
    tail = terminal_tail(features[-1:], absorbing[None, :], [trajectory.outcome], gamma)
    features[-2] += tail[0]
    return features[:-1]


def residuals(episodes, policy, groups, speed, comfort) -> tuple[float, list[float]]:
    """The scale-free residual and its ω for a candidate, on Trajectories."""
    from irl.girl import recover
    from irl.girl_inputs import GIRL_GAMMA, episode_rows, pad

    scores = [policy.scores(episode_rows(t)) for t in episodes]
    features = [episode_features(t, speed, comfort, GIRL_GAMMA) for t in episodes]
    (padded_scores, mask), (padded_features, _) = pad(scores), pad(features)
    result = recover(padded_scores, padded_features, GIRL_GAMMA, mask=mask, groups=groups)
    return result.scale_free_residual, result.scale_free_weights.round(3).tolist()


ROLLOUTS = 250
"""Fresh episodes of θ_E for the `rollouts` column (as the behaviour round trip)."""


def sources(run: Path, workers: int):
    """θ_E, and per gradient source its episodes (Trajectories) and baseline groups."""
    from irl.demos.dataset import DemoSet
    from irl.girl_inputs import rollout_cases
    from irl.policy import LinearGaussianPolicy
    from sumo_net.rollout import RolloutPool

    demos = DemoSet.load(run / "demos.csv")
    policy = LinearGaussianPolicy.load(run / "expert_policy.npz")
    cases = rollout_cases(demos, seed=0, episodes=ROLLOUTS)
    with RolloutPool(workers) as pool:
        rollouts = pool.run(policy, cases)
    groups = np.array([c.initial_speed for c in cases])
    return policy, {"demos": (demos.trajectories(), None), "rollouts": (rollouts, groups)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=Path("runs/shipped"))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    policy, data = sources(args.run, args.workers)
    lines = [
        "# Reward features: how stationary can any ω make the SUMO demonstrator?",
        "",
        f"`python bench/feature_screen.py --run {args.run}` (the shipped road's demos and θ_E). "
        "Scale-free residual min ‖Ĵω‖ on unit-norm Jacobian columns (0: some ω makes θ_E stationary; "
        "1: none beats one feature) and the ω̃ that attains it (stop · speed · comfort, on unit-norm "
        "columns). ϕ1 is the stop bump of every set.",
        "",
        "| candidate | ϕ2 | ϕ3 | residual, demos | ω̃, demos | residual, rollouts | ω̃, rollouts |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, (speed_text, speed, comfort_text, comfort) in CANDIDATES.items():
        cells = []
        for episodes, groups in data.values():
            residual, weights = residuals(episodes, policy, groups, speed, comfort)
            cells += [f"{residual:.3f}", " · ".join(f"{w:.2f}" for w in weights)]
        lines.append(f"| {name} | {speed_text} | {comfort_text} | {' | '.join(cells)} |")
    (HERE / "feature_screen.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
