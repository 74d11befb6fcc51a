"""Reward candidates under their exact optimum: does the driver that optimises GIRL's ω drive like its
demonstrations?

For each candidate (reward features, GIRL's gradient source, ϕ2's exponent), style (normal, aggressive,
conservative) and seed: SUMO demonstrations → θ_E → GIRL → ω → `agent.planner.plan`, the exact optimum
of ω on the default road → greedy drives from 30–70 km/h in 5 km/h steps, compared with each style's
own demonstrations on the style metrics in units of the pooled within-style spread (as
`apprentice.round_trips.behaviour_round_trip`, without its RL learners: the optimum is what any
learner could at best reach). Writes bench/reward_optimum.md and .csv.

    python bench/reward_optimum.py [--seeds 0 1 2] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

HERE = Path(__file__).resolve().parent
CANDIDATES = {
    "smooth, demos": ("smooth", "demos", 4.0),
    "smooth, rollouts": ("smooth", "rollouts", 4.0),
    "braking, rollouts": ("braking", "rollouts", 4.0),
    "smooth, rollouts, ϕ2 exponent 8": ("smooth", "rollouts", 8.0),
    "braking, rollouts, ϕ2 exponent 8": ("braking", "rollouts", 8.0),
}
"""name → (reward feature set, GIRL's gradient source, `RewardConfig.speed_exponent`)."""


def style_data(pool, seed: int) -> dict:
    """Per style: its demonstrations' metrics and per-episode variance, and θ_E."""
    from apprentice.round_trips import STYLES, make_demos, style_metrics
    from irl.expert_fit import fit_expert

    data = {}
    for style in STYLES:
        demos, good = make_demos(pool, style, 150, seed)
        variance = pd.DataFrame([style_metrics([t]) for t in good]).var()
        data[style] = (demos, fit_expert(demos, "good").policy, style_metrics(good), variance)
    return data


def optimum_metrics(pool, candidate: tuple, demos, expert, seed: int) -> tuple[list, dict, int]:
    """GIRL's ω for one candidate and style, and its optimum's style metrics and sign runs."""
    from agent.planner import plan
    from apprentice.round_trips import BEHAVIOUR_ROLLOUTS, GRID_KMH, style_metrics
    from irl.girl_inputs import GIRL_GAMMA, girl_inputs
    from irl.reward import Reward
    from irl.reward_features import RewardConfig
    from irl.reward_fit import fit_girl
    from sumo_net.env import DEFAULT_SCENARIO
    from sumo_net.rollout import Case
    from sumo_net.scenario import Scenario

    features, source, exponent = candidate
    config = RewardConfig(speed_exponent=exponent)
    inputs = girl_inputs(
        demos, expert, features, source, config, pool=pool, seed=seed, episodes=BEHAVIOUR_ROLLOUTS
    )
    reward = Reward(fit_girl(inputs, GIRL_GAMMA).weights, features, config)
    optimum = plan(reward, GIRL_GAMMA, Scenario.load(DEFAULT_SCENARIO))
    drives = pool.run(optimum, [Case(kmh / 3.6, seed=i) for i, kmh in enumerate(GRID_KMH)])
    ran = sum(t.outcome == "ran_stop" for t in drives)
    return reward.weights.round(3).tolist(), style_metrics(drives), ran


def rows_for_seed(pool, seed: int) -> list[dict]:
    """One row per candidate and style for one seed."""
    from apprentice.round_trips import STYLES, within_style_scale

    data = style_data(pool, seed)
    experts = pd.DataFrame({s: d[2] for s, d in data.items()}).T
    scale = within_style_scale([d[3] for d in data.values()])
    rows = []
    for name, candidate in CANDIDATES.items():
        for style, (demos, expert, _, _) in data.items():
            weights, metrics, ran = optimum_metrics(pool, candidate, demos, expert, seed)
            learned = pd.Series(metrics)
            gaps = ((learned - experts.loc[style]) / scale).abs()
            distances = {o: float(np.linalg.norm((learned - experts.loc[o]) / scale)) for o in STYLES}
            rows.append(
                {
                    "candidate": name, "seed": seed, "style": style, "weights": weights,
                    **{f"optimum_{k}": v for k, v in metrics.items()},
                    **{f"demos_{k}": v for k, v in experts.loc[style].items()},
                    "ran_stop": ran, "largest_gap": float(gaps.max()),
                    "closest": min(distances, key=distances.get),
                }
            )  # fmt: skip
            print(rows[-1], flush=True)
    return rows


def write_tables(results: pd.DataFrame, seeds: list[int]) -> None:
    from apprentice.report.blocks import markdown_table

    results["holds"] = results["closest"] == results["style"]
    summary = results.groupby("candidate", sort=False).agg(
        closest_to_own_style=("holds", "sum"),
        within_one_spread=("largest_gap", lambda g: int((g <= 1.0).sum())),
        median_largest_gap=("largest_gap", "median"),
        sign_runs=("ran_stop", "sum"),
        rows=("holds", "size"),
    )
    shown = ["candidate", "seed", "style", "weights"]
    shown += [c for c in results if c.startswith(("optimum_", "demos_"))]
    shown += ["largest_gap", "closest"]
    lines = [
        "# Reward candidates under their exact optimum",
        "",
        f"`python bench/reward_optimum.py --seeds {' '.join(map(str, seeds))}`: per candidate, style "
        "and seed, GIRL's ω (stop · speed · comfort) on 150 SUMO demonstrations of the style and its "
        "θ_E (`rollouts`: 250 episodes of θ_E from 5 starts), then ω's exact optimum on the default "
        "road (`agent.planner`), driven from 30–70 km/h. A gap is |optimum − own demonstrations| in "
        "pooled within-style spreads; the target of a reward is ≤ 1 on every metric.",
        "",
        markdown_table(summary.reset_index(), digits=2),
        "",
        markdown_table(results[shown], digits=3),
        "",
    ]
    (HERE / "reward_optimum.md").write_text("\n".join(lines))


def main() -> None:
    from sumo_net.rollout import RolloutPool

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    rows = []
    with RolloutPool(args.workers) as pool:
        for seed in args.seeds:
            rows += rows_for_seed(pool, seed)
            results = pd.DataFrame(rows)
            results.to_csv(HERE / "reward_optimum.csv", index=False)
            write_tables(results, args.seeds)


if __name__ == "__main__":
    main()
