"""The test of a reward on roads (issue #24): the optimum of a run's girl.json and every learner, on the
run's own roads (seen), on 12 roads of an unseen family and from starts of 30-90 km/h.

For each run folder it evaluates every policy the run has, with the optimum and SUMO's driver, on the
shipped family batch (configs/batches/family.toml: the run's roads as seen, configs/families/unseen.toml
seed 1 as unseen, fair starts of 30-90 km/h) into `<run>/evaluation-family`, then reports per family:
success, sign runs, each behaviour gap to SUMO's driver (`apprentice.evaluation.headline`), and DDPG's
return against the optimum's under the recovered reward at GIRL's γ (the discount it was recovered and
planned at) on the cases both ran, against issue #24's targets.

    python bench/reward_roads.py runs/family_rules runs/shipped [--workers 2]

Writes each run's section of bench/reward_roads.md (between its `marks`; a rerun on a folder replaces
only that section, the others and the prose stay) and its entry of bench/reward_roads.json, each
merged under the file's lock (`bench/shared_files.py`): runs on other folders at the same time keep
theirs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from apprentice.evaluation.headline import headline_table  # noqa: E402
from apprentice.evaluation.optimum import OPTIMUM_CACHE  # noqa: E402
from apprentice.evaluation.resolve import load_run, resolve_policies, run_batch  # noqa: E402
from apprentice.evaluation.results import load_metrics, load_trajectories  # noqa: E402
from apprentice.evaluation.runner import evaluate  # noqa: E402
from bench.shared_files import replace_text, shared_file  # noqa: E402
from irl.reward import Reward  # noqa: E402
from irl.reward_fit import girl_gamma  # noqa: E402
from sumo_net.env import STATE_FIELDS  # noqa: E402
from sumo_net.trajectory import Trajectory  # noqa: E402

HERE = Path(__file__).resolve().parent
BATCH = ROOT / "configs/batches/family.toml"
OUT = "evaluation-family"
TARGETS = {
    "optimum unseen success ≥ 95 %, no sign run": lambda r: (
        r["optimum_unseen_success"] >= 0.95 and r["optimum_unseen_ran_stop"] == 0
    ),
    "optimum unseen: median time to stop within 10 %": lambda r: (
        abs(r["optimum_unseen_tts_rel"]) <= 0.10
    ),
    "optimum unseen: median peak braking within 25 %": lambda r: (
        abs(r["optimum_unseen_brake_rel"]) <= 0.25
    ),
    "optimum unseen: median cruise/limit within 0.03": lambda r: (
        abs(r["optimum_unseen_cruise_gap"]) <= 0.03
    ),
    "DDPG ≥ 95 % seen and unseen, no sign run": lambda r: (
        min(r["ddpg_seen_success"], r["ddpg_unseen_success"]) >= 0.95 and r["ddpg_ran_stop"] == 0
    ),
    "DDPG return within 3 % of the optimum's (seen)": lambda r: abs(r["ddpg_return_gap_rel"]) <= 0.03,
}
"""Issue #24's targets, each a test of one run's numbers (`run_numbers`)."""
DDPG_NUMBERS = ("ddpg_seen_success", "ddpg_unseen_success", "ddpg_ran_stop", "optimum_seen_return",
                "ddpg_seen_return", "ddpg_return_gap_rel")  # fmt: skip
"""`run_numbers`' keys that need DDPG in the run."""
PARTS = ("success", "stopped_in_window", "speed_ok", "comfort_ok")
"""metrics.csv's verdict columns, as rates per policy and family."""
SHOWN = {"label": "policy", "family": "family", "success": "success %", "stopped_in_window": "stop ok %",
         "speed_ok": "speed ok %", "comfort_ok": "comfort ok %", "ran_stop": "ran stop",
         "cruise_ratio_gap": "Δ cruise/limit", "peak_braking_ms2_gap_rel": "Δ peak braking %",
         "stop_distance_m_gap": "Δ stop (m)", "time_to_stop_s_gap_rel": "Δ time to stop %"}  # fmt: skip
"""The per-family table's columns and labels (shares shown in %)."""


def evaluate_run(folder: Path, workers: int) -> tuple[Path, float, float, int]:
    """Every policy of the run (and the optimum, SUMO's driver) on the family batch, every episode
    run: the evaluation folder, its wall seconds, the seconds the optimum's plans took and how many
    roads were planned (those without a plan cached in the run)."""
    run = load_run(folder)
    batch = run_batch(run, BATCH)
    policies, _ = resolve_policies(run, None)
    out = folder / OUT
    cached = len(list(run.path(OPTIMUM_CACHE).glob("*.npz")))
    evaluation = evaluate(run, batch, policies, out, workers, full=True)
    account = json.loads((out / "evaluation.json").read_text())
    planned = len(list(run.path(OPTIMUM_CACHE).glob("*.npz"))) - cached
    return out, evaluation.wall_s, float(account["optimum_plans_s"]), planned


def saved_trajectories(
    out: Path, metrics: pd.DataFrame, policy: str
) -> Iterator[tuple[str, Trajectory]]:
    """(case id, trajectory) of each case `policy` drove without error in `metrics`, from its saved
    states in the evaluation folder `out` (the steps' actions are not saved: zeros)."""
    states = load_trajectories(out / "trajectories" / f"{policy}.npz")
    mine = metrics[(metrics["policy"] == policy) & (metrics["error"] == "")]
    for case_id, outcome in zip(mine["case_id"], mine["outcome"], strict=True):
        rows = states[case_id]
        final = float(rows[-1, STATE_FIELDS.index("d_stop")])
        yield case_id, Trajectory(rows, np.zeros(len(rows) - 1), outcome, final)


def girl_returns(run_folder: Path, out: Path, metrics: pd.DataFrame, policy: str) -> pd.Series:
    """Each case's return of `policy` under the run's reward at GIRL's γ, from its saved states."""
    reward, gamma = Reward.from_girl(run_folder / "girl.json"), girl_gamma(run_folder / "girl.json")
    values = {
        case_id: reward.discounted_return(trajectory, gamma)
        for case_id, trajectory in saved_trajectories(out, metrics, policy)
    }
    return pd.Series(values, dtype=float)


def family_rows(metrics: pd.DataFrame) -> pd.DataFrame:
    """Per family and policy: success and its parts, sign runs and the behaviour gaps (headline's, per
    family)."""
    tables = []
    for family in ("seen", "unseen"):
        part = metrics[metrics["family"] == family]
        table = headline_table(part).drop(columns=["success_seen", "success_unseen"])
        rates = part.groupby("policy")[list(PARTS)].mean()
        for position, column in enumerate(PARTS, start=2):
            table.insert(position, column, table["policy"].map(rates[column]))
        tables.append(table.assign(family=family))
    return pd.concat(tables, ignore_index=True)


def run_numbers(folder: Path, out: Path, rows: pd.DataFrame, metrics: pd.DataFrame) -> dict:
    """The numbers issue #24's targets name, for one run (DDPG's nan where the run has no DDPG)."""

    def row(policy: str, family: str) -> pd.Series:
        return rows[(rows["policy"] == policy) & (rows["family"] == family)].iloc[0]

    optimum = row("optimum", "unseen")
    numbers = {
        "optimum_unseen_success": optimum["success"],
        "optimum_unseen_ran_stop": int(optimum["ran_stop"]),
        "optimum_unseen_tts_rel": optimum["time_to_stop_s_gap_rel"],
        "optimum_unseen_brake_rel": optimum["peak_braking_ms2_gap_rel"],
        "optimum_unseen_cruise_gap": optimum["cruise_ratio_gap"],
    }
    if "ddpg" not in set(rows["policy"]):
        return {**numbers, **dict.fromkeys(DDPG_NUMBERS, float("nan"))}
    ddpg_seen, ddpg_unseen = row("ddpg", "seen"), row("ddpg", "unseen")
    seen = metrics[metrics["family"] == "seen"]
    ddpg, best = girl_returns(folder, out, seen, "ddpg"), girl_returns(folder, out, seen, "optimum")
    both = ddpg.index.intersection(best.index)
    gap = float((best[both].mean() - ddpg[both].mean()) / abs(best[both].mean()))
    return {
        **numbers,
        "ddpg_seen_success": ddpg_seen["success"], "ddpg_unseen_success": ddpg_unseen["success"],
        "ddpg_ran_stop": int(ddpg_seen["ran_stop"] + ddpg_unseen["ran_stop"]),
        "optimum_seen_return": float(best[both].mean()), "ddpg_seen_return": float(ddpg[both].mean()),
        "ddpg_return_gap_rel": gap,
    }  # fmt: skip


def verdict(name: str, numbers: dict) -> str:
    """yes / no for one target of `TARGETS`; "not run" for DDPG's on a run without DDPG."""
    if name.startswith("DDPG") and np.isnan(numbers["ddpg_seen_success"]):
        return "not run"
    return "yes" if TARGETS[name](numbers) else "no"


def ddpg_return_line(numbers: dict, gamma: float) -> str:
    """DDPG's mean return against the optimum's on the seen cases, or that the run has no DDPG."""
    if np.isnan(numbers["ddpg_seen_return"]):
        return "The run has no DDPG (`apprentice train ddpg` was not run on it)."
    return (f"DDPG's mean return under ω at γ {gamma} on the seen cases: "
            f"{numbers['ddpg_seen_return']:.3f}; the optimum's {numbers['optimum_seen_return']:.3f} "
            f"(DDPG {100 * numbers['ddpg_return_gap_rel']:.1f} % below it).")  # fmt: skip


def run_section(folder: Path, workers: int) -> tuple[list[str], dict]:
    """One run's part of the report: the evaluation, its per-family table and the targets."""
    from apprentice.report.blocks import markdown_table

    out, wall_s, plans_s, planned = evaluate_run(folder, workers)
    metrics = load_metrics(out / "metrics.csv")
    rows = family_rows(metrics)
    numbers = run_numbers(folder, out, rows, metrics)
    girl = json.loads((folder / "girl.json").read_text())
    weights = " · ".join(f"{name} {value:.3f}" for name, value in girl["weights"].items())
    cases = metrics.groupby("family")["case_id"].nunique().to_dict()
    shown = rows[list(SHOWN)].copy()
    percent = [*PARTS, "peak_braking_ms2_gap_rel", "time_to_stop_s_gap_rel"]
    shown[percent] = (100 * shown[percent]).round(1)
    shown = shown.rename(columns=SHOWN)
    verdicts = pd.DataFrame(
        {"target": list(TARGETS), "met": [verdict(name, numbers) for name in TARGETS]}
    )
    lines = [
        f"## {folder} (ω = {weights}; GIRL γ {girl['gamma']})",
        "",
        f"`apprentice evaluate --run {folder} --batch configs/batches/family.toml --out "
        f"{folder}/{OUT}`: {cases.get('seen', 0)} seen and {cases.get('unseen', 0)} unseen cases per "
        f"policy, {wall_s:.0f} s on {workers} workers, of which {plans_s:.0f} s planning the optimum "
        f"on {planned} roads (the others' plans were cached in the run).",
        "",
        markdown_table(shown),
        "",
        ddpg_return_line(numbers, girl["gamma"]),
        "",
        markdown_table(verdicts),
        "",
    ]
    return lines, numbers


HEADER = [
    "# The test of a reward on roads: the optimum and every learner on seen and unseen families",
    "",
    "Each section is one run, written by the command named at its top. Success is `sumo_net.success` "
    "from fair starts (`sumo_net.trajectory.fair_start`); Δ is the policy's median minus SUMO's "
    "driver's on the same cases of the family, rel. that over SUMO's median "
    "(`apprentice.evaluation.headline`).",
    "",
]
"""The report's opening, written when bench/reward_roads.md does not exist yet."""


def marks(folder: Path) -> tuple[str, str]:
    """The comment lines around one run's section: a rerun on the folder replaces what lies between."""
    return f"<!-- reward_roads.py: {folder} -->", f"<!-- /reward_roads.py: {folder} -->"


def merge_section(report: str, folder: Path, section: list[str]) -> str:
    """`report` with the run's marked section replaced by `section` (appended if it has none): the
    other runs' sections and the prose between them stay as they are."""
    start, end = marks(folder)
    block = "\n".join([start, *section, end])
    if start in report and end in report:
        head, rest = report.split(start, 1)
        return head + block + rest.split(end, 1)[1]
    return report.rstrip("\n") + "\n\n" + block + "\n"


def record(report_path: Path, json_path: Path, folder: Path, section: list[str], numbers: dict) -> None:
    """The run's section of the report and its entry of the JSON, each merged into the file as it
    stands now, under its lock (`bench/shared_files.py`): a run of this bench on other folders at the
    same time keeps its sections."""
    with shared_file(report_path) as report:
        replace_text(report_path, merge_section(report or "\n".join(HEADER), folder, section))
    with shared_file(json_path) as saved:
        results = {**(json.loads(saved) if saved else {}), str(folder): numbers}
        replace_text(json_path, json.dumps(results, indent=2, default=float) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="run folders (make train's)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    for folder in args.runs:
        section, numbers = run_section(folder, args.workers)
        ran = (
            f"`python bench/reward_roads.py {folder} --workers {args.workers}` (commit "
            f"{commit.stdout.strip()}, {time.strftime('%Y-%m-%d', time.gmtime())}, 2 shared cores)."
        )
        section = [section[0], "", ran, *section[1:]]
        record(HERE / "reward_roads.md", HERE / "reward_roads.json", folder, section, numbers)
        print("\n".join(section))


if __name__ == "__main__":
    main()
