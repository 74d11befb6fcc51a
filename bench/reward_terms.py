"""Reward terms on roads: which feature set, recovered by GIRL on a family, has an optimum that drives
unseen roads like the SUMO demonstrator?

For each candidate (terms, rule weights or GIRL's simplex, gradient source, expert class): GIRL on the
demonstrations of the 12 training roads of configs/family.toml (150 SUMO `normal` episodes, 30 bad,
25–70 km/h; θ_E fitted on the good ones), then `agent.planner.plan` of the recovered reward (at GIRL's
γ) on each of `--roads` roads of configs/families/unseen.toml (sampling seed 2, as
`bench/expert_family.py`'s unseen family), driven from 30, 45, 60, 75 and 90 km/h, keeping starts at
most 1.3 × the road's first limit (the fair rule of issue 24). Against SUMO's driver (the road's car,
the `normal` preset, nothing drawn) on the same cases: success (`sumo_net.success`), sign runs, and
the medians of time to stop, peak braking and cruise/limit (`sumo_net.metrics`).

    python bench/reward_terms.py [--roads 4] [--workers 2] [--only NAME ...]

With `--only`, the named candidates' rows replace theirs in bench/reward_terms.json (the others are
kept, merged under the file's lock as it stands at each write: `--only` runs at the same time keep
each other's rows) and the table is rewritten with every row; the commands that made it are listed.

Writes bench/reward_terms.md and bench/reward_terms.json (the table, the command, date and commit).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.expert_family import TRAIN_FAMILY, sumo_trajectories  # noqa: E402
from bench.shared_files import replace_text, shared_file  # noqa: E402

HERE = Path(__file__).resolve().parent
UNSEEN_FAMILY = {"family": str(ROOT / "configs/families/unseen.toml"), "seed": 2}
START_KMH = (30.0, 45.0, 60.0, 75.0, 90.0)
START_CAP = 1.3
"""A start is at most this multiple of the road's first limit (issue 24's fair rule)."""
RULED = ("stop", "speed", "comfort", "overspeed", "anticipation")
RULES = {"stop": 1.0, "overspeed": 100.0, "anticipation": 100.0}
"""The rule weights of the split: the stop term sets the scale (its column is the active one); the
limit hinges, which the demonstrator hardly touches, are made strong enough that the optimum keeps to
the limits (100: 10 % over the limit costs as much as a step of the stop term far from the line)."""
LINEAR_RULES = {"stop": 1.0, "overspeed_linear": 10.0, "anticipation_linear": 10.0}
"""The split's rule weights on the linear hinges: 10 % over a limit costs 10 × 0.1 = 1, as the squared
hinges' 100 × 0.1² (the same price at 10 %, but a price that does not vanish near the bound)."""
BASIS = ("braking_over_1_5", "braking_over_2_5", "braking_over_3_5")
"""Three of irl.reward_terms' braking basis (`BRAKING_BASIS_MS2`), 1 m/s² apart."""
FINE_BASIS = ("braking_over_2", "braking_over_2_5", "braking_over_3")
"""The basis from 2 m/s² on, 0.5 m/s² apart."""
ALL_BASIS = (
    "braking_over_1_5",
    "braking_over_2",
    "braking_over_2_5",
    "braking_over_3",
    "braking_over_3_5",
)
"""The whole basis, 1.5–3.5 m/s² by 0.5."""
CANDIDATES: dict[str, dict] = {
    "smooth, simplex, demos, linear (configs/family.toml)": {"features": "smooth", "source": "demos"},
    "smooth, simplex, rollouts, linear": {"features": "smooth", "source": "rollouts"},
    "smooth, simplex, demos, mlp": {"features": "smooth", "source": "demos", "expert": "mlp"},
    "smooth, simplex, rollouts, mlp": {"features": "smooth", "source": "rollouts", "expert": "mlp"},
    "smooth, split (stop 1), demos, mlp": {
        "features": "smooth", "source": "demos", "expert": "mlp", "rules": {"stop": 1.0}},
    "smooth + overspeed + anticipation, simplex, demos, mlp": {
        "features": RULED, "source": "demos", "expert": "mlp"},
    "smooth + overspeed + anticipation, split (rules), demos, mlp": {
        "features": RULED, "source": "demos", "expert": "mlp", "rules": RULES},
    "smooth + overspeed + anticipation, split (rules), rollouts, mlp": {
        "features": RULED, "source": "rollouts", "expert": "mlp", "rules": RULES},
    "smooth + overspeed + anticipation, split (rules), demos, linear": {
        "features": RULED, "source": "demos", "rules": RULES},
    "smooth with hard_braking + rules, split (rules), demos, mlp": {
        "features": ("stop", "speed", "hard_braking", "overspeed", "anticipation"),
        "source": "demos", "expert": "mlp", "rules": RULES},
    "smooth with hard_braking + rules, split (anticipation 1000), demos, mlp": {
        "features": ("stop", "speed", "hard_braking", "overspeed", "anticipation"),
        "source": "demos", "expert": "mlp",
        "rules": {"stop": 1.0, "overspeed": 100.0, "anticipation": 1000.0}},
    "stop + comfort + overspeed + anticipation, simplex, demos, mlp": {
        "features": ("stop", "comfort", "overspeed", "anticipation"), "source": "demos",
        "expert": "mlp"},
    "stop + hard_braking + overspeed + anticipation, simplex, demos, mlp": {
        "features": ("stop", "hard_braking", "overspeed", "anticipation"), "source": "demos",
        "expert": "mlp"},
    "stop + comfort + linear rules, simplex, demos, mlp": {
        "features": ("stop", "comfort", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "smooth + linear rules, simplex, demos, mlp": {
        "features": ("stop", "speed", "comfort", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + hard_braking + linear rules, simplex, demos, mlp": {
        "features": ("stop", "hard_braking", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + comfort + hard_braking + linear rules, simplex, demos, mlp": {
        "features": ("stop", "comfort", "hard_braking", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + comfort + linear rules, split (linear rules), demos, mlp": {
        "features": ("stop", "comfort", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp", "rules": LINEAR_RULES},
    "smooth with hard_braking + linear rules, split (linear rules), demos, mlp": {
        "features": ("stop", "speed", "hard_braking", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp", "rules": LINEAR_RULES},
    "progress + comfort + stop_demand + rules, split (rules), demos, mlp": {
        "features": ("stop", "progress", "comfort", "stop_demand", "overspeed", "anticipation"),
        "source": "demos", "expert": "mlp", "rules": RULES},
    "stop + comfort + braking basis + linear rules, simplex, demos, mlp": {
        "features": ("stop", "comfort", *BASIS, "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + braking basis + linear rules, simplex, demos, mlp": {
        "features": ("stop", *BASIS, "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + comfort + braking_over_2_5 + linear rules, simplex, demos, mlp": {
        "features": ("stop", "comfort", "braking_over_2_5", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + comfort + braking basis + linear rules, split (linear rules), demos, mlp": {
        "features": ("stop", "comfort", *BASIS, "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp", "rules": LINEAR_RULES},
    "stop + braking_over_2_5 + linear rules, simplex, demos, mlp": {
        "features": ("stop", "braking_over_2_5", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + braking basis from 2 + linear rules, simplex, demos, mlp": {
        "features": ("stop", *FINE_BASIS, "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + throttle + braking_over_2_5 + linear rules, simplex, demos, mlp": {
        "features": ("stop", "throttle", "braking_over_2_5", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + throttle + braking basis + linear rules, simplex, demos, mlp": {
        "features": ("stop", "throttle", *ALL_BASIS, "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + throttle + braking_over_2_5 + linear rules, split (linear rules), demos, mlp": {
        "features": ("stop", "throttle", "braking_over_2_5", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp", "rules": LINEAR_RULES},
    "stop + comfort_over_b_c + linear rules, simplex, demos, mlp": {
        "features": ("stop", "comfort_over_b_c", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
    "stop + comfort_over_b_c_linear + linear rules, simplex, demos, mlp": {
        "features": ("stop", "comfort_over_b_c_linear", "overspeed_linear", "anticipation_linear"),
        "source": "demos", "expert": "mlp"},
}  # fmt: skip
"""name → GirlSettings fields (features, source, rules) and the expert class (default linear)."""
VERDICT_PARTS = ("stopped_in_window", "speed_ok", "comfort_ok")
"""The parts of `sumo_net.success` whose share is reported beside it."""


def training_data(work: Path, workers: int) -> tuple:
    """The 12 training roads' demonstrations (made once under `work`) and θ_E of each class."""
    from apprentice.config import scenario_folders
    from irl.demos.dataset import DemoSet
    from irl.demos.generate import DemoSpec, generate_demos
    from irl.expert_fit import fit_expert
    from irl.policy_io import LINEAR, ExpertClass

    roads = [str(f) for f in scenario_folders(TRAIN_FAMILY, workers=workers)]
    path = work / "demos.csv"
    if not path.is_file():
        spec = DemoSpec("normal", 150, 30, (25.0, 70.0), 0, roads)
        generate_demos(spec, workers, path, ["bench/reward_terms.py"])
    demos = DemoSet.load(path)
    classes = {"linear": LINEAR, "mlp": ExpertClass("mlp")}
    experts = {k: fit_expert(demos, "good", policy_class=c).policy for k, c in classes.items()}
    return demos, experts


def unseen_cases(n_roads: int, workers: int) -> list:
    """The cases: each of `n_roads` unseen roads from every start of `START_KMH` within the cap."""
    return fair_cases({**UNSEEN_FAMILY, "n": n_roads}, workers)


def fair_cases(family: dict, workers: int) -> list:
    """Each road of `family` (a `[scenario]` table) from every start of `START_KMH` within the cap."""
    from apprentice.config import scenario_folders
    from sumo_net.rollout import Case
    from sumo_net.scenario import Scenario

    roads = scenario_folders(family, workers=workers)
    cases = []
    for road in roads:
        first_limit = Scenario.load(road).limits[0].speed
        for kmh in START_KMH:
            if kmh / 3.6 <= START_CAP * first_limit + 1e-9:
                cases.append(Case(kmh / 3.6, seed=len(cases), scenario=str(road)))
    return cases


def drive_metrics(trajectories: list) -> dict:
    """Success (and the share of each of its parts that holds) and sign runs over the cases, and the
    medians of the style metrics."""
    from sumo_net.metrics import cruise_ratio, peak_braking, time_to_stop
    from sumo_net.trajectory import success

    verdicts = [success(t) for t in trajectories]
    return {
        "success": float(np.mean([v.success for v in verdicts])),
        **{part: float(np.mean([getattr(v, part) for v in verdicts])) for part in VERDICT_PARTS},
        "sign_runs": int(sum(t.outcome == "ran_stop" for t in trajectories)),
        "time_to_stop_s": float(np.nanmedian([time_to_stop(t) for t in trajectories])),
        "peak_braking_ms2": float(np.median([peak_braking(t) for t in trajectories])),
        "cruise_ratio": float(np.median([cruise_ratio(t) for t in trajectories])),
    }


def optimum_drives(reward, cases: list, pool, grid=None) -> list:
    """The planner's optimum of `reward` on each case's road (planned once per road, on `grid`, default
    `PlannerGrid()`), driven."""
    from agent.planner import PlannerGrid, plan
    from irl.girl_inputs import GIRL_GAMMA
    from sumo_net.scenario import Scenario

    trajectories = []
    for road in dict.fromkeys(case.scenario for case in cases):
        optimum = plan(reward, GIRL_GAMMA, Scenario.load(road), grid or PlannerGrid())
        trajectories += pool.run(optimum, [c for c in cases if c.scenario == road])
    return trajectories


def candidate_row(name: str, spec: dict, data: tuple, cases: list, pool) -> dict:
    """GIRL's ω and residual for one candidate, and its optimum's metrics on the cases."""
    from irl.girl_inputs import GIRL_GAMMA, girl_inputs
    from irl.reward import Reward
    from irl.reward_fit import GirlSettings, fit_girl

    demos, experts = data
    settings = GirlSettings(spec["features"], spec["source"], rules=spec.get("rules", {}))
    expert = experts[spec.get("expert", "linear")]
    start = time.perf_counter()
    inputs = girl_inputs(demos, expert, settings.features, settings.source, pool=pool, seed=0)
    result = fit_girl(inputs, GIRL_GAMMA, 0, 0, settings.rule_columns())
    reward = Reward(result.weights, settings.features)
    girl_seconds = time.perf_counter() - start
    drives = optimum_drives(reward, cases, pool)
    return {
        "candidate": name,
        "weights": dict(zip(reward.terms, result.weights.round(4).tolist(), strict=True)),
        "residual": result.scale_free_residual,
        "girl_s": girl_seconds,
        "plan_and_drive_s": time.perf_counter() - start - girl_seconds,
        **drive_metrics(drives),
    }


def gaps(row: dict, sumo: dict) -> dict:
    """The targets' gaps to the demonstrator: relative for time to stop and peak braking, absolute
    for cruise/limit."""
    return {
        "time_to_stop_gap": row["time_to_stop_s"] / sumo["time_to_stop_s"] - 1.0,
        "peak_braking_gap": row["peak_braking_ms2"] / sumo["peak_braking_ms2"] - 1.0,
        "cruise_gap": row["cruise_ratio"] - sumo["cruise_ratio"],
    }


def write_report(rows: list[dict], sumo: dict, cases: list, commands: list[str], roads: int) -> None:
    from apprentice.report.blocks import markdown_table

    order = list(CANDIDATES)
    rows = sorted(rows, key=lambda r: order.index(r["candidate"]) if r["candidate"] in order else 99)
    table = pd.DataFrame([{**r, **gaps(r, sumo)} for r in rows]).drop(columns=["weights"])
    weights = pd.DataFrame([{"candidate": r["candidate"], **r["weights"]} for r in rows])
    ran = "; ".join(commands)
    lines = [
        "# Reward terms on roads: the optimum of GIRL's ω on unseen roads",
        "",
        f"{ran} ({time.strftime('%Y-%m-%d')}; 2 cores shared with other work). GIRL on 150 SUMO "
        f"demonstrations of the 12 training roads of configs/family.toml, then the exact optimum "
        f"(`agent.planner.plan`, γ 0.995) of the recovered ω on {roads} roads of "
        f"configs/families/unseen.toml (seed 2): {len(cases)} cases from 30–90 km/h, each start at most "
        f"1.3 × the road's first limit. Gaps are to SUMO's `normal` driver on the same cases: time to "
        f"stop and peak braking relative (targets ±10 %, ±25 %), cruise/limit absolute (±0.03). "
        f"Residual: girl.json's scale-free residual (the split's ‖J_r w_r + J_s ω‖ / ‖J_r w_r‖; the "
        f"simplex's min ‖Ĵω‖; target ≤ 0.1).",
        "",
        "SUMO's driver on the same cases: " + ", ".join(f"{k} {v:.3g}" for k, v in sumo.items()),
        "",
        markdown_table(table, digits=3),
        "",
        "Recovered weights (normalised to sum 1; rule terms at their fixed ratio):",
        "",
        markdown_table(weights.fillna(""), digits=4),
        "",
    ]
    replace_text(HERE / "reward_terms.md", "\n".join(lines))
    replace_text(
        HERE / "reward_terms.json",
        json.dumps({"commands": commands, "sumo": sumo, "rows": rows}, indent=1),
    )


def previous_rows(saved: str | None, only: list[str] | None) -> tuple[list[dict], list[str]]:
    """With `--only`: the rows and commands of bench/reward_terms.json's text `saved` as it stands
    now, less the candidates rerun (nothing without `--only`: a full run replaces the table)."""
    if not only or saved is None:
        return [], []
    saved_json = json.loads(saved)
    return [r for r in saved_json["rows"] if r["candidate"] not in only], saved_json["commands"]


def save(
    mine: list[dict], sumo: dict, cases: list, command: str, roads: int, only: list[str] | None
) -> None:
    """This run's rows merged into bench/reward_terms.json as it stands now, under its lock
    (`bench/shared_files.py`), and the table rewritten from them: an `--only` run on other
    candidates at the same time keeps its rows."""
    path = HERE / "reward_terms.json"
    with shared_file(path) as saved:
        rows, commands = previous_rows(saved, only)
        commands += [] if command in commands else [command]
        write_report(rows + mine, sumo, cases, commands, roads)


def main() -> None:
    from sumo_net.rollout import RolloutPool

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--roads", type=int, default=4)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--work", type=Path, default=Path("/tmp/reward_terms"))
    parser.add_argument("--only", nargs="*", help="candidate names (default: all)")
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    data = training_data(args.work, args.workers)
    cases = unseen_cases(args.roads, args.workers)
    sumo = drive_metrics(sumo_trajectories(cases))
    print("sumo", sumo, flush=True)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=ROOT).stdout.strip()  # fmt: skip
    command = f"python bench/reward_terms.py --roads {args.roads} --workers {args.workers}"
    if args.only:
        command += " --only " + " ".join(f"'{name}'" for name in args.only)
    command = f"`{command}` (commit {commit})"
    rows: list[dict] = []
    with RolloutPool(args.workers) as pool:
        for name, spec in CANDIDATES.items():
            if args.only and name not in args.only:
                continue
            rows.append(candidate_row(name, spec, data, cases, pool))
            print({**rows[-1], **gaps(rows[-1], sumo)}, flush=True)
            save(rows, sumo, cases, command, args.roads, args.only)


if __name__ == "__main__":
    main()
