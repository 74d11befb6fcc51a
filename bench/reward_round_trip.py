"""The reward round trip over seeds: ω* → REINFORCE → samples → GIRL → ω̂, on both feature sets.

`apprentice.round_trips.reward_round_trip` (as `apprentice validate` runs it: 900 REINFORCE iterations,
5000 samples) for each seed; writes bench/reward_round_trip.md and .csv. The target: median L2
‖ω̂ − ω*‖ ≤ 0.1 on both feature sets.

    python bench/reward_round_trip.py [--seeds 0 1 2] [--iterations 300] [--workers 2]
        [--policy mlp] [--parameters all] [--features smooth] [--samples 5000]

Another `--iterations` writes bench/reward_round_trip_<iterations>.md and .csv; `--policy mlp` (the
expert in the MLP class, REINFORCE and GIRL on its last layer) bench/reward_round_trip_mlp[...].md, and
with `--parameters all` (both on every weight of the network) bench/reward_round_trip_mlp_all[...].md;
another `--samples` adds `_<samples>s`, other `--seeds` than 0 1 2 `_seeds<a>-<b>`.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

HERE = Path(__file__).resolve().parent


def main() -> None:
    from apprentice.round_trips import ROUND_TRIP_ITERATIONS, ROUND_TRIP_SAMPLES, reward_round_trip
    from irl.policy_io import POLICY_CLASSES, ExpertClass
    from irl.policy_parameters import PARAMETER_SETS, PolicyParameters
    from sumo_net.pools import make_pool

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--iterations", type=int, default=ROUND_TRIP_ITERATIONS)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--policy", choices=POLICY_CLASSES, default="linear", help="the expert's class")
    parser.add_argument("--parameters", choices=PARAMETER_SETS, default="last_layer")
    parser.add_argument("--features", nargs="+", default=["paper", "smooth"])
    parser.add_argument("--samples", type=int, default=ROUND_TRIP_SAMPLES)
    args = parser.parse_args()
    name = "reward_round_trip" + ("" if args.policy == "linear" else f"_{args.policy}")
    name += "_all" if args.policy == "mlp" and args.parameters == "all" else ""
    name += "" if args.iterations == ROUND_TRIP_ITERATIONS else f"_{args.iterations}"
    name += "" if args.samples == ROUND_TRIP_SAMPLES else f"_{args.samples}s"
    name += "" if args.seeds == [0, 1, 2] else "_seeds" + "-".join(map(str, args.seeds))
    policy_class = ExpertClass(args.policy)
    tables = []
    with tempfile.TemporaryDirectory() as scratch, make_pool(args.workers) as pool:
        for seed in args.seeds:
            out = Path(scratch) / str(seed)
            table = reward_round_trip(
                pool, out, args.iterations, args.samples, seed, policy_class, tuple(args.features),
                PolicyParameters(args.parameters),
            )  # fmt: skip
            tables.append(table.assign(seed=seed))
            print(tables[-1].to_string(index=False), flush=True)
            write_tables(name, args, pd.concat(tables, ignore_index=True))


def write_tables(name: str, args: argparse.Namespace, results: pd.DataFrame) -> None:
    """bench/<name>.csv and .md with the seeds done so far (rewritten after each seed, so that a long
    run stopped early keeps what it measured; the .md says which seeds it holds)."""
    from apprentice.report.blocks import markdown_table

    results.to_csv(HERE / f"{name}.csv", index=False)
    summary = ["l2", "residual_gradient", "gradient_end_over_start", "widest_interval", "conditioning"]
    medians = results.groupby("features")[[*summary, "girl_seconds", "reinforce_seconds"]].median()
    done = sorted(set(results["seed"]))
    lines = [
        "# The reward round trip",
        "",
        f"`python bench/reward_round_trip.py --seeds {' '.join(map(str, args.seeds))} --iterations "
        f"{args.iterations} --policy {args.policy} --parameters {args.parameters} --features "
        f"{' '.join(args.features)} --samples {args.samples}`: the expert's class {args.policy} (an "
        f"MLP: REINFORCE and GIRL on its {args.parameters} parameters); ω* → REINFORCE "
        f"({args.iterations} iterations, 5 starts with a baseline each) → {args.samples} episodes → "
        "GIRL → ω̂, per feature set and seed; the target is a median L2 ‖ω̂ − ω*‖ ≤ 0.1. Residual: "
        "‖Jω*‖ / max column, how stationary the trained policy is; gradient_end_over_start: "
        "REINFORCE's gradient norm over its last 20 iterations / its first 20; widest_interval: the "
        "widest 5–95 % bootstrap interval of ω̂ (GIRL's noise); conditioning: σ_min / σ_max of the "
        "column-normalised J (how well the data pin ω). Seconds: wall time on this machine.",
        "",
        f"Seeds done: {' '.join(map(str, done))} of {' '.join(map(str, args.seeds))}.",
        "",
        markdown_table(results, digits=3),
        "",
        "Medians over the seeds done:",
        "",
        markdown_table(medians.reset_index(), digits=3),
        "",
    ]
    (HERE / f"{name}.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
