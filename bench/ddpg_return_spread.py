"""DDPG's return gap to the optimum over every learner setting and seed benched on one reward.

`bench/reward_roads.py` records each run's numbers in bench/reward_roads.json. The runs that share the
reference run's reward (the same optimum: its mean discounted return on the seen cases, to 1e-9) differ
only in DDPG's settings and seed. This table sorts their DDPG actors by the return gap (the optimum's
mean return minus DDPG's, over the optimum's, on the seen cases both drove) and counts how many meet
issue 24's two DDPG targets as `bench/reward_roads.py` judges them (`TARGETS`): ≥ 95 % success on the
seen and on the unseen family with no sign run, and a gap within 3 %. Runs with the same DDPG return
(to 1e-12) hold the same actor and count once. Reads the JSON only (no SUMO); writes
bench/ddpg_return_spread.md.

    python bench/ddpg_return_spread.py [--reference runs/family_rules]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from apprentice.report.blocks import markdown_table  # noqa: E402
from bench.reward_roads import HERE, TARGETS  # noqa: E402

SUCCESS, GAP = (
    "DDPG ≥ 95 % seen and unseen, no sign run",
    "DDPG return within 3 % of the optimum's (seen)",
)
"""The names of issue 24's two DDPG targets in `TARGETS`."""


def same_reward_runs(results: dict[str, dict], reference: str) -> pd.DataFrame:
    """The runs whose optimum scores the reference's seen return, one row per distinct DDPG actor
    (columns: run, seen %, unseen %, ran stop, gap %, the gap as a share, within the gap's target,
    meets both targets, and the other runs of the same actor), sorted by the gap."""
    optimum = results[reference]["optimum_seen_return"]
    runs: dict[float, list[str]] = {}
    for run, numbers in results.items():
        actor = round(numbers["ddpg_seen_return"], 12)
        same = math.isclose(numbers["optimum_seen_return"], optimum, rel_tol=1e-9)
        if same and not math.isnan(actor):
            runs.setdefault(actor, []).append(run)
    ordered = sorted(runs.values(), key=lambda names: results[names[0]]["ddpg_return_gap_rel"])
    return pd.DataFrame([actor_row(names, results[names[0]]) for names in ordered])


def actor_row(names: list[str], numbers: dict) -> dict:
    """One actor's runs (the first named, the rest listed), success shares (%), sign runs, return gap
    (%) and whether it meets every target."""
    seen, unseen = numbers["ddpg_seen_success"], numbers["ddpg_unseen_success"]
    within = TARGETS[GAP](numbers)
    return {
        "run": names[0],
        "seen %": f"{100 * seen:.1f}",
        "unseen %": f"{100 * unseen:.1f}",
        "ran stop": int(numbers["ddpg_ran_stop"]),
        "gap %": f"{100 * numbers['ddpg_return_gap_rel']:.2f}",
        "gap": numbers["ddpg_return_gap_rel"],
        "within": within,
        "meets": "yes" if within and TARGETS[SUCCESS](numbers) else "no",
        "same actor": ", ".join(names[1:]),
    }


def report(table: pd.DataFrame, reference: str, stamp: str) -> list[str]:
    """The markdown: the command and `stamp` (its commit and date), the gap's quartiles and the
    counts against the targets, the table."""
    low, quarter, median, upper = 100 * np.percentile(table["gap"], [0, 25, 50, 75])
    shown = table.drop(columns=["gap", "within"])
    return [
        "# DDPG's return gap to the optimum on one reward, over its learner settings and seeds",
        "",
        f"`python bench/ddpg_return_spread.py --reference {reference}` ({stamp}, from "
        "bench/reward_roads.json; each run's setting is in its section of bench/reward_roads.md).",
        "",
        f"{len(table)} distinct DDPG actors on {reference}'s reward. Return gap: least {low:.2f} %, "
        f"quartiles {quarter:.2f} / {median:.2f} / {upper:.2f} %; "
        f"within 3 %: {int(table['within'].sum())}; "
        f"meeting both DDPG targets (≥ 95 % seen and unseen with no sign run, and the gap within 3 %): "
        f"{int((table['meets'] == 'yes').sum())}.",
        "",
        markdown_table(shown),
        "",
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", default="runs/family_rules", help="a run of reward_roads.json")
    args = parser.parse_args()
    results = json.loads((HERE / "reward_roads.json").read_text())
    if math.isnan(results.get(args.reference, {}).get("ddpg_seen_return", math.nan)):
        parser.error(f"bench/reward_roads.json: no run {args.reference!r} with DDPG and the optimum")
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    stamp = f"commit {commit.stdout.strip()}, {time.strftime('%Y-%m-%d', time.gmtime())}"
    lines = report(same_reward_runs(results, args.reference), args.reference, stamp)
    (HERE / "ddpg_return_spread.md").write_text("\n".join(lines))
    print("\n".join(lines[:6]))


if __name__ == "__main__":
    main()
