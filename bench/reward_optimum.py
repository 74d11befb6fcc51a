"""Reward candidates under their exact optimum: does the driver that optimises GIRL's ω drive like its
demonstrations?

For each candidate (reward features, GIRL's gradient source, ϕ2's exponent), style (normal, aggressive,
conservative) and seed: SUMO demonstrations → θ_E → GIRL → ω → `agent.planner.plan`, the exact optimum
of ω on the default road → greedy drives from 30–70 km/h in 5 km/h steps, compared with each style's
own demonstrations on the style metrics in units of the pooled within-style spread (as
`apprentice.round_trips.behaviour_round_trip`, without its RL learners: the optimum is what any
learner could at best reach). Writes bench/reward_optimum.md and .csv.

    python bench/reward_optimum.py [--seeds 0 1 2] [--workers 2]

The candidates' rows lead `bench/reward_candidates.md`.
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
    "smooth, demos, p 4, γ 0.995 (the previous default)": ("smooth", "demos", 4.0, 0.995),
    "smooth, rollouts, p 4, γ 0.995": ("smooth", "rollouts", 4.0, 0.995),
    "braking, rollouts, p 4, γ 0.995": ("braking", "rollouts", 4.0, 0.995),
    "smooth, rollouts, p 8, γ 0.995": ("smooth", "rollouts", 8.0, 0.995),
    "smooth, rollouts, p 8, γ 0.998": ("smooth", "rollouts", 8.0, 0.998),
    "braking, rollouts, p 8, γ 0.998": ("braking", "rollouts", 8.0, 0.998),
}
"""name → (reward feature set, GIRL's gradient source, ϕ2's exponent p (`RewardConfig.speed_exponent`),
GIRL's γ, under which the optimum is planned too)."""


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


def optimum_metrics(pool, candidate: tuple, demos, expert, seed: int) -> dict:
    """GIRL's ω and scale-free residual for one candidate and style, and its optimum's style metrics,
    sign runs and successes (`sumo_net.success`) from the 9 starts."""
    from agent.planner import plan
    from apprentice.round_trips import BEHAVIOUR_ROLLOUTS, GRID_KMH, style_metrics
    from irl.girl_inputs import girl_inputs
    from irl.reward import Reward
    from irl.reward_features import RewardConfig
    from irl.reward_fit import fit_girl
    from sumo_net.env import DEFAULT_SCENARIO
    from sumo_net.rollout import Case
    from sumo_net.scenario import Scenario
    from sumo_net.trajectory import success

    features, source, exponent, gamma = candidate
    config = RewardConfig(speed_exponent=exponent)
    inputs = girl_inputs(
        demos, expert, features, source, config, gamma, pool, seed, episodes=BEHAVIOUR_ROLLOUTS
    )
    result = fit_girl(inputs, gamma)
    reward = Reward(result.weights, features, config)
    optimum = plan(reward, gamma, Scenario.load(DEFAULT_SCENARIO))
    drives = pool.run(optimum, [Case(kmh / 3.6, seed=i) for i, kmh in enumerate(GRID_KMH)])
    return {
        "weights": reward.weights.round(3).tolist(),
        "scale_free_residual": result.scale_free_residual,
        "metrics": style_metrics(drives),
        "ran_stop": sum(t.outcome == "ran_stop" for t in drives),
        "successes": sum(success(t).success for t in drives),
    }


def rows_for_seed(pool, seed: int) -> list[dict]:
    """One row per candidate and style for one seed."""
    from apprentice.round_trips import STYLES, within_style_scale

    data = style_data(pool, seed)
    experts = pd.DataFrame({s: d[2] for s, d in data.items()}).T
    scale = within_style_scale([d[3] for d in data.values()])
    rows = []
    for name, candidate in CANDIDATES.items():
        for style, (demos, expert, _, _) in data.items():
            found = optimum_metrics(pool, candidate, demos, expert, seed)
            learned = pd.Series(found["metrics"])
            gaps = ((learned - experts.loc[style]) / scale).abs()
            distances = {o: float(np.linalg.norm((learned - experts.loc[o]) / scale)) for o in STYLES}
            rows.append(
                {
                    "candidate": name, "seed": seed, "style": style, "weights": found["weights"],
                    "residual": found["scale_free_residual"],
                    **{f"optimum_{k}": v for k, v in found["metrics"].items()},
                    **{f"demos_{k}": v for k, v in experts.loc[style].items()},
                    "successes": found["successes"], "ran_stop": found["ran_stop"],
                    "largest_gap": float(gaps.max()), "closest": min(distances, key=distances.get),
                }
            )  # fmt: skip
            print(rows[-1], flush=True)
    return rows


def write_tables(results: pd.DataFrame, seeds: list[int]) -> None:
    from apprentice.report.blocks import markdown_table
    from apprentice.round_trips import GRID_KMH

    results["holds"] = results["closest"] == results["style"]
    summary = results.groupby("candidate", sort=False).agg(
        median_residual=("residual", "median"),
        closest_to_own_style=("holds", "sum"),
        within_one_spread=("largest_gap", lambda g: int((g <= 1.0).sum())),
        median_largest_gap=("largest_gap", "median"),
        successes=("successes", "sum"),
        sign_runs=("ran_stop", "sum"),
        rows=("holds", "size"),
    )
    summary["drives"] = summary.pop("rows") * len(GRID_KMH)
    shown = ["candidate", "seed", "style", "weights", "residual"]
    shown += [c for c in results if c.startswith(("optimum_", "demos_"))]
    shown += ["largest_gap", "closest"]
    lines = [
        "# Reward candidates under their exact optimum",
        "",
        f"`python bench/reward_optimum.py --seeds {' '.join(map(str, seeds))}`: per candidate, style "
        "and seed, GIRL's ω (stop · speed · comfort) on 150 SUMO demonstrations of the style and its "
        "θ_E (`rollouts`: 250 episodes of θ_E from 5 starts), then ω's exact optimum on the default "
        "road (`agent.planner`), driven from 30–70 km/h. A gap is |optimum − own demonstrations| in "
        "pooled within-style spreads; the target of a reward is ≤ 1 on every metric. Residual: GIRL's "
        "scale-free residual (`irl.girl.GirlResult.scale_free_residual`). Successes: `sumo_net.success` "
        "of the optimum's drives (9 starts per row).",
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
