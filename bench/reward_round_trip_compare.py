"""The MLP expert's reward round trips side by side: last layer against every weight, a constant step
against a Robbins–Monro decay, REINFORCE from SUMO's demonstrations' clone against from ω*'s optimum's
clone (`--start optimum`), and why ω̂ misses.

Reads the tables that `bench/reward_round_trip.py --policy mlp` wrote (each run's own .md names its
command) and writes bench/reward_round_trip_mlp_parameters.md: per run, the median over its seeds of
the L2 error, of what says whether the trained policy was stationary (the residual ‖Jω*‖ over the
largest column, REINFORCE's gradient norm at its end over its start), of GIRL's noise (the widest 5–95 %
bootstrap interval) and of how well the data pin ω (the column-normalised J's conditioning), and the
cost. Runs written before a column existed show it empty.

    python bench/reward_round_trip_compare.py
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

HERE = Path(__file__).resolve().parent

OPTIMUM_100 = "optimum's clone, 100 it., η 0.001, mean from 50"
OPTIMUM_300 = "optimum's clone, η 0.004, τ 20 after 150, mean from 250"
"""`--start optimum` runs: REINFORCE from the MLP cloned on ω*'s noisy exact optimum."""
RUNS = {
    "reward_round_trip_mlp_300_2000s.csv": "last layer, η 0.001 constant",
    "reward_round_trip_mlp_300_2000s_decay.csv": "last layer, η 0.002, decay after 100, τ 20",
    "reward_round_trip_mlp_300_2000s_decay_lr004.csv": "last layer, η 0.004, decay after 200, τ 10",
    "reward_round_trip_mlp_900_2000s_decay_lr004.csv": "last layer, 900 it., η 0.004, τ 30 after 600",
    "reward_round_trip_mlp_all_300_2000s.csv": "every weight, η 0.001 constant",
    "reward_round_trip_mlp_100_2000s_mean50_optimum.csv": OPTIMUM_100,
    "reward_round_trip_mlp_300_2000s_mean250_optimum_decay.csv": OPTIMUM_300,
    "reward_round_trip_mlp_300_2000s_seeds2_mean250_optimum_decay.csv": OPTIMUM_300,
}
"""The runs compared, by table (300 REINFORCE iterations unless the label says, 2000 samples each;
each .md names its command); tables with the same label would be one run split over processes."""
COLUMNS = ("l2", "residual_gradient", "residual_for_target", "gradient_end_over_start",
           "widest_interval", "conditioning", "smallest_singular", "girl_seconds",
           "reinforce_seconds")  # fmt: skip


def run_table(name: str) -> pd.DataFrame:
    """A run's rows with the widest interval and the smallest singular value derived where missing."""
    table = pd.read_csv(HERE / name)
    intervals = table["interval_5_95"].map(ast.literal_eval).map(np.array)
    table["widest_interval"] = intervals.map(lambda a: float(np.max(a[:, 1] - a[:, 0])))
    if "singular_values" in table:
        table["smallest_singular"] = table["singular_values"].map(lambda s: ast.literal_eval(s)[-1])
    return table.reindex(columns=[*table.columns.union(COLUMNS, sort=False)])


def main() -> None:
    from apprentice.report.blocks import markdown_table
    from bench.reward_round_trip import run_stamp

    found = {name: label for name, label in RUNS.items() if (HERE / name).exists()}
    tables = [run_table(name).assign(run=label) for name, label in found.items()]
    rows = pd.concat(tables, ignore_index=True)
    rows = rows[rows["features"] == "smooth"]
    medians = rows.groupby("run", sort=False)[list(COLUMNS)].median()
    medians.insert(0, "seeds", rows.groupby("run", sort=False)["seed"].apply(lambda s: " ".join(
        map(str, sorted(s)))))  # fmt: skip
    per_seed = rows[["run", "seed", "recovered", "interval_5_95", "l2", "residual_gradient",
                     "residual_for_target"]]  # fmt: skip
    lines = [
        "# The MLP expert's reward round trip: last layer against every weight, constant step "
        "against a decay, from the demonstrations' clone and from the optimum's",
        "",
        "`python bench/reward_round_trip_compare.py`, from the tables of "
        + ", ".join(f"`bench/{name}`" for name in found)
        + f" (each run's .md names its command and commit; this table {run_stamp()}). "
        "ω* = (0.6, 0.1, 0.3), smooth features, 300 REINFORCE iterations unless the run says, "
        "2000 samples; medians over the seeds of each run. residual_gradient: ‖Jω*‖ / max column "
        "(0: the trained policy is stationary under ω*); residual_for_target: the residual the "
        "target L2 ≤ 0.1 needs (0.1 σ_min of J on the plane Σ δ = 0, over the max column; empty "
        "for runs from before it was reported); gradient_end_over_start: REINFORCE's gradient "
        "norm over its last 20 iterations / its first 20; widest_interval: GIRL's widest 5–95 % "
        "bootstrap interval; conditioning and smallest_singular: of the column-normalised J. "
        "Seconds on 2 shared cores.",
        "",
        markdown_table(medians.reset_index(), digits=4),
        "",
        "Per seed:",
        "",
        markdown_table(per_seed, digits=4),
        "",
    ]
    (HERE / "reward_round_trip_mlp_parameters.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
