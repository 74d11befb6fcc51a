"""The reward round trip over seeds: ω* → REINFORCE → samples → GIRL → ω̂, on both feature sets.

`apprentice.round_trips.reward_round_trip` (as `apprentice validate` runs it: 900 REINFORCE iterations,
5000 samples) for each seed; writes bench/reward_round_trip.md and .csv. The target: median L2
‖ω̂ − ω*‖ ≤ 0.1 on both feature sets.

    python bench/reward_round_trip.py [--seeds 0 1 2] [--iterations 300] [--workers 2]
        [--policy mlp] [--parameters all] [--features smooth] [--samples 5000]
        [--learning-rate 0.002 --decay-after 100 --decay-iterations 20] [--precondition fisher]
        [--average-from 100] [--start optimum]
        [--name NAME]

Another `--iterations` writes bench/reward_round_trip_<iterations>.md and .csv; `--policy mlp` (the
expert in the MLP class, REINFORCE and GIRL on its last layer) bench/reward_round_trip_mlp[...].md, and
with `--parameters all` (both on every weight of the network) bench/reward_round_trip_mlp_all[...].md;
another `--samples` adds `_<samples>s`, other `--seeds` than 0 1 2 `_seeds<a>-<b>`, a step-size decay
(REINFORCE's Robbins–Monro schedule, `agent.reinforce`) `_decay`, Adam in Fisher-whitened coordinates
`_fisher`, the mean of the iterates from iteration k `_mean<k>`, REINFORCE started from the expert cloned
on ω*'s noisy exact optimum (`--start optimum`, `apprentice.round_trips.optimum_start`) `_optimum`;
`--name` sets the name outright.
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
    from agent.reinforce import PRECONDITIONERS
    from apprentice.round_trips import (
        CONSTANT_STEP,
        ROUND_TRIP_ITERATIONS,
        ROUND_TRIP_SAMPLES,
        ROUND_TRIP_STARTS,
        StepSchedule,
        reward_round_trip,
    )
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
    parser.add_argument("--learning-rate", type=float, default=CONSTANT_STEP.learning_rate)
    parser.add_argument("--decay-after", type=int, default=0)
    parser.add_argument("--decay-iterations", type=int, default=0, help="0: a constant step")
    parser.add_argument(
        "--precondition", choices=PRECONDITIONERS, default=CONSTANT_STEP.precondition,
        help="fisher: Adam in the coordinates where θ_E's Fisher information is the identity",
    )  # fmt: skip
    parser.add_argument(
        "--average-from", type=int, default=0,
        help="the policy is the mean of REINFORCE's iterates from this iteration on (0: the last)",
    )  # fmt: skip
    parser.add_argument(
        "--start", choices=ROUND_TRIP_STARTS, default="demos",
        help="REINFORCE's start: the expert cloned from SUMO's demos, or from ω*'s noisy exact optimum",
    )  # fmt: skip
    parser.add_argument("--name", help="output name under bench/ (default: from the arguments)")
    parser.add_argument("--logs", help="keep REINFORCE's logs and policies here (default: dropped)")
    args = parser.parse_args()
    step = StepSchedule(
        args.learning_rate, args.decay_after, args.decay_iterations, args.precondition,
        args.average_from,
    )  # fmt: skip
    name, stamp = args.name or default_name(args, step), run_stamp()
    policy_class = ExpertClass(args.policy)
    tables = []
    with tempfile.TemporaryDirectory() as scratch, make_pool(args.workers) as pool:
        for seed in args.seeds:
            out = Path(args.logs or scratch) / str(seed)
            table = reward_round_trip(
                pool, out, args.iterations, args.samples, seed, policy_class, tuple(args.features),
                PolicyParameters(args.parameters), step, args.start,
            )  # fmt: skip
            tables.append(table.assign(seed=seed))
            print(tables[-1].to_string(index=False), flush=True)
            write_tables(name, args, pd.concat(tables, ignore_index=True), stamp)


def default_name(args: argparse.Namespace, step) -> str:
    """bench/<name> from the arguments that differ from `apprentice validate`'s (module docstring)."""
    from apprentice.round_trips import CONSTANT_STEP, ROUND_TRIP_ITERATIONS, ROUND_TRIP_SAMPLES

    name = "reward_round_trip" + ("" if args.policy == "linear" else f"_{args.policy}")
    name += "_all" if args.policy == "mlp" and args.parameters == "all" else ""
    name += "" if args.iterations == ROUND_TRIP_ITERATIONS else f"_{args.iterations}"
    name += "" if args.samples == ROUND_TRIP_SAMPLES else f"_{args.samples}s"
    name += "" if args.seeds == [0, 1, 2] else "_seeds" + "-".join(map(str, args.seeds))
    name += "" if step.precondition == CONSTANT_STEP.precondition else f"_{step.precondition}"
    name += f"_mean{step.average_from}" if step.average_from else ""
    name += "" if args.start == "demos" else f"_{args.start}"
    return name + ("" if step.decay_iterations == 0 else "_decay")


def command_line(args: argparse.Namespace) -> str:
    """The command that reruns this study."""
    return (
        f"python bench/reward_round_trip.py --seeds {' '.join(map(str, args.seeds))} --iterations "
        f"{args.iterations} --policy {args.policy} --parameters {args.parameters} --features "
        f"{' '.join(args.features)} --samples {args.samples} --learning-rate {args.learning_rate} "
        f"--decay-after {args.decay_after} --decay-iterations {args.decay_iterations} "
        f"--precondition {args.precondition} --average-from {args.average_from} --start {args.start}"
    )


def run_stamp() -> str:
    """The UTC date and the commit now (with `+` when the tree has changes): taken when a study
    starts."""
    import datetime
    import subprocess

    def git(*words: str) -> str:
        return subprocess.run(["git", *words], capture_output=True, text=True, cwd=HERE).stdout

    commit = git("rev-parse", "--short", "HEAD").strip() + ("+" if git("status", "--porcelain") else "")
    return f"{datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC, commit {commit}"


SUMMARY = [
    "l2",
    "residual_gradient",
    "residual_for_target",
    "gradient_end_over_start",
    "widest_interval",
    "conditioning",
    "girl_seconds",
    "reinforce_seconds",
]


def write_tables(name: str, args: argparse.Namespace, results: pd.DataFrame, stamp: str) -> None:
    """bench/<name>.csv and .md with the seeds done so far (rewritten after each seed, so that a long
    run stopped early keeps what it measured; the .md says which seeds it holds); `stamp`: when and
    on which commit the run started (`run_stamp`)."""
    from apprentice.report.blocks import markdown_table

    results.to_csv(HERE / f"{name}.csv", index=False)
    medians = results.groupby("features")[[c for c in SUMMARY if c in results]].median()
    done = sorted(set(results["seed"]))
    lines = [
        "# The reward round trip",
        "",
        f"`{command_line(args)}` (started {stamp}): the expert's class {args.policy} (an MLP: "
        f"REINFORCE and GIRL on its {args.parameters} parameters); ω* → REINFORCE ({args.iterations} "
        "iterations, 5 starts with a baseline each; Adam's step `--learning-rate`, constant for "
        "`--decay-after` iterations, then η τ / (τ + t − decay_after) with τ = `--decay-iterations`, "
        f"0: constant) → {args.samples} episodes → GIRL → ω̂, per feature set and seed; the target is "
        "a median L2 ‖ω̂ − ω*‖ ≤ 0.1. residual_gradient: ‖Jω*‖ / max column, how stationary the "
        "trained policy is; residual_for_target: 0.1 σ_min(J B) / max column, the residual below "
        "which the first-order error ‖(J B)⁺ J ω*‖ is under 0.1 wherever the residual points (B: the "
        "plane Σ δ = 0; `apprentice.round_trips.sum_zero_singular`); gradient_end_over_start: "
        "REINFORCE's gradient norm over its last 20 iterations / its first 20; widest_interval: the "
        "widest 5–95 % bootstrap interval of ω̂ (GIRL's noise); conditioning: σ_min / σ_max of the "
        "column-normalised J. Seconds: wall time on 2 cores shared with other jobs.",
        "",
        f"Seeds done: {' '.join(map(str, done))} of {' '.join(map(str, args.seeds))}.",
        "",
        markdown_table(results, digits=3),
        "",
        "Medians over the seeds done:",
        "",
        markdown_table(medians.reset_index(), digits=4),
        "",
    ]
    (HERE / f"{name}.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
