"""The test of a recovered reward: optimised from scratch, does it drive like its demonstrations?

For each style (normal, aggressive, conservative) and seed: SUMO demonstrations → θ_E → GIRL →
REINFORCE from θ_E, DDPG from scratch, and the exact optimum of ω (`agent.planner`) → greedy drives
from 30–70 km/h, compared with the style's own
demonstrations on the style metrics, in units of the pooled within-style spread
(`apprentice.round_trips.behaviour_round_trip`); and the return gap, the demonstrators' and the
policy's mean discounted return under the recovered ω from the same starts. Writes
bench/reward_test.md and .csv (`reward_test_scale_free.*` for that objective).

    python bench/reward_test.py [--seeds 0 1 2] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

HERE = Path(__file__).resolve().parent
SHOWN = {
    "policy": "style",
    "learner": "learner",
    "girl_weights": "GIRL's ω (stop · speed · comfort)",
    "policy_cruise_ratio": "cruise / limit",
    "policy_peak_braking_ms2": "peak braking (m/s²)",
    "policy_stop_distance_m": "stop (m)",
    "policy_time_to_stop_s": "time to stop (s)",
    "largest_metric_gap": "largest gap (spreads)",
    "closest_expert": "closest style",
    "return_demonstrations": "return, demos",
    "return_policy": "return, policy",
}


def _expert_rows(table: pd.DataFrame) -> pd.DataFrame:
    """The demonstrations' own metrics, one row per style (from the REINFORCE rows)."""
    rows = table[table["learner"] == "reinforce"]
    experts = {c.replace("expert_", ""): rows[c] for c in rows if c.startswith("expert_")}
    return pd.DataFrame({"style": rows["policy"], **experts}).reset_index(drop=True)


def main() -> None:
    from apprentice.report.blocks import markdown_table
    from apprentice.round_trips import behaviour_round_trip
    from sumo_net.rollout import RolloutPool

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--objective", choices=["raw", "scale_free"], default="raw")
    parser.add_argument("--features", choices=["paper", "smooth", "braking"], default="smooth")
    args = parser.parse_args()
    variant = [x for x in (args.objective, args.features) if x not in ("raw", "smooth")]
    name = "_".join(["reward_test", *variant])
    tables = []
    with tempfile.TemporaryDirectory() as scratch, RolloutPool(args.workers) as pool:
        for seed in args.seeds:
            table = behaviour_round_trip(
                pool, Path(scratch) / str(seed), 60, seed, objective=args.objective,
                features=args.features,
            )  # fmt: skip
            tables.append(table.assign(seed=seed))
    results = pd.concat(tables, ignore_index=True)
    results.to_csv(HERE / f"{name}.csv", index=False)
    lines = [
        "# The test of a recovered reward",
        "",
        f"`python bench/reward_test.py --seeds {' '.join(map(str, args.seeds))} "
        f"--objective {args.objective} --features {args.features}`: GIRL's objective "
        f"`{args.objective}` (`irl.girl.reward_weights`), reward features `{args.features}`; "
        "`apprentice.round_trips.behaviour_round_trip` per seed (GIRL on 250 "
        "rollouts of θ_E from 5 start speeds, γ 0.995; REINFORCE from θ_E, DDPG from scratch at GIRL's "
        "γ, 300 episodes at most, and ω's exact optimum on the road (`agent.planner`); greedy drives "
        "from 30–70 km/h in 5 km/h steps). A gap is "
        "|policy − own demonstrations| in units of the pooled within-style spread; the target is ≤ 1 "
        "on every metric, and the policy closest to its own style. Returns: mean discounted return "
        "under the recovered ω from the good demonstrations' own starts.",
        "",
    ]
    for seed, table in results.groupby("seed"):
        lines += [
            f"## Seed {seed}",
            "",
            "Demonstrations:",
            "",
            markdown_table(_expert_rows(table), 2),
            "",
        ]
        shown = table[list(SHOWN)].rename(columns=SHOWN)
        lines += ["Learned policies:", "", markdown_table(shown, 2), ""]
    results["return_gap"] = results["return_policy"] - results["return_demonstrations"]
    summary = results.groupby("learner", sort=False).agg(
        holds=("holds", "sum"),
        within_one_spread=("within_one_spread", "sum"),
        median_largest_gap=("largest_metric_gap", "median"),
        median_return_gap=("return_gap", "median"),
        rows=("holds", "size"),
    )
    lines += ["## Over all seeds", "", markdown_table(summary.reset_index(), 2), ""]
    (HERE / f"{name}.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
