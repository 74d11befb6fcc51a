"""The expert's policy classes, linear and MLP (`[expert] policy`), on the shipped road and on families.

For each class, fitted as the pipeline's `policy` stage fits it (`irl.expert_fit.fit_expert`, good
episodes):

1. held-out R² of the mean pedal: the fit on four fifths of the good episodes, scored on the other
   fifth (drawn with `--seed`), on the shipped road's demonstrations and on a 50-road family's, with the
   seconds the full fit takes (all good episodes of the 150);
2. GIRL's cost on each class (configs/family.toml's settings);
3. the paper's stop check (30, 45, 60 and 70 km/h) on every road of the 12-road training family, the
   expert fitted on its demonstrations, and SUMO's own driver (the `normal` preset, no draws) on the
   same starts;
4. behaviour cloning (the expert's mean, driven greedily) on 100 cases of the seen family (50 fresh roads
   of configs/families/train.toml, starts 30-70 km/h) and of an unseen one (50 roads of
   configs/families/unseen.toml: approaches to 900 m, limits to 90 km/h, cars to 1900 kg, starts
   30-90 km/h), SUMO's driver beside.

    apprentice train demos --config configs/shipped.toml          # runs/shipped/demos.csv
    apprentice train demos --config configs/family.toml           # runs/family/demos.csv (12 roads)
    apprentice train demos --config <family.toml with n = 50, name = "family50">
    python bench/expert_family.py --shipped runs/shipped/demos.csv --family12 runs/family/demos.csv \
        --family50 runs/family50/demos.csv

Writes bench/expert_family.md and bench/expert_family.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from apprentice.config import scenario_folders  # noqa: E402
from apprentice.evaluation.resolve import reference_driver, style_preset  # noqa: E402
from irl.demos.dataset import DemoSet  # noqa: E402
from irl.demos.sumo_drivers import ExpertEpisode, run_expert_episode  # noqa: E402
from irl.expert_fit import CHECK_SPEEDS_KMH, fit_expert, r2_score  # noqa: E402
from irl.mlp_fit import validation_episodes  # noqa: E402
from irl.policy_io import LINEAR, ExpertClass  # noqa: E402
from sumo_net import StopSignEnv  # noqa: E402
from sumo_net.env import OBS_FIELDS  # noqa: E402
from sumo_net.pools import make_pool  # noqa: E402
from sumo_net.rollout import Case  # noqa: E402
from sumo_net.scenario import Scenario  # noqa: E402
from sumo_net.trajectory import Trajectory, success  # noqa: E402

HERE = Path(__file__).resolve().parent
CLASSES = {"linear": LINEAR, "mlp": ExpertClass("mlp")}
FAMILIES = {
    "seen": (ROOT / "configs/families/train.toml", 1, (30.0, 70.0)),
    "unseen": (ROOT / "configs/families/unseen.toml", 2, (30.0, 90.0)),
}
"""Behaviour cloning's families: file, sampling seed, start speeds (km/h)."""
CLONING_ROADS, CLONING_CASES = 50, 100
SPLITS = 3
"""Held-out splits (seeds `--seed` onwards) of the R² table's spread."""
TRAIN_FAMILY = {"family": str(ROOT / "configs/families/train.toml"), "n": 12, "seed": 0}
"""The 12-road family of configs/family.toml (its demonstrations are --family12)."""


def held_out_r2(path: Path, seed: int) -> list[dict]:
    """Per class: R² of the mean on the held-out fifth of the good episodes (split with `seed`, and
    with the next two seeds for their spread), and the full fit's seconds."""
    demos = DemoSet.load(path)
    good = demos.rows[demos.rows["label"] == "good"].reset_index(drop=True)
    rows = []
    for name, kind in CLASSES.items():
        scores = []
        for split in range(seed, seed + SPLITS):
            held = validation_episodes(good["episode"].to_numpy(), split)
            policy = fit_expert(DemoSet(good[~held], demos.meta), "good", policy_class=kind).policy
            mean = _mean_pedal(policy.greedy(), good[held])
            scores.append(r2_score(good["pedal"].to_numpy()[held], mean))
        start = time.perf_counter()
        fit_expert(demos, "good", policy_class=kind)
        seconds = time.perf_counter() - start
        rows.append(
            {"demonstrations": str(path), "class": name, "episodes": demos.n_episodes,
             "held-out R²": scores[0], f"min–max over {SPLITS} splits":
             f"{min(scores):.3f}–{max(scores):.3f}", "fit s": seconds}
        )  # fmt: skip
    return rows


def _mean_pedal(policy, rows: pd.DataFrame) -> np.ndarray:
    """The greedy policy's pedal on each row's state."""
    return policy.act_batch(rows[list(OBS_FIELDS)].to_numpy())


def sumo_trajectories(cases: list[Case]) -> list[Trajectory]:
    """SUMO's driver (each road's car with the `normal` preset, nothing drawn) on each case."""
    env, trajectories = StopSignEnv(), []
    try:
        for case in cases:
            scenario = Scenario.load(case.scenario)
            driver = reference_driver(scenario, style_preset(scenario, "normal"))
            trajectories.append(run_expert_episode(env, ExpertEpisode(case, "normal", driver)))
    finally:
        env.close()
    return trajectories


def outcomes(family12: Path, roads: list[str], cases: list[Case], workers: int) -> pd.DataFrame:
    """Each class's greedy expert (fitted on the 12 roads' demonstrations) and SUMO's driver on each
    case: one row per policy and case with its verdict (`sumo_net.trajectory.success`)."""
    demos = DemoSet.load(family12)
    runs = {}
    with make_pool(workers) as pool:
        for name, kind in CLASSES.items():
            expert = fit_expert(demos, "good", policy_class=kind).policy
            runs[f"expert, {name}"] = pool.run(expert.greedy(), cases)
    runs["SUMO driver"] = sumo_trajectories(cases)
    records = []
    for name, trajectories in runs.items():
        for case, trajectory in zip(cases, trajectories, strict=True):
            verdict = success(trajectory)
            records.append(
                {"policy": name, "road": roads.index(case.scenario),
                 "start_kmh": case.initial_speed * 3.6, "success": verdict.success,
                 "stop_m": verdict.stop_distance, "settle_s": verdict.settle_time,
                 "overspeed_pct": 100 * verdict.overspeed, "peak_abs_a": verdict.peak_abs_acceleration}
            )  # fmt: skip
    return pd.DataFrame.from_records(records)


def stop_checks(family12: Path, workers: int) -> pd.DataFrame:
    """The stop check's speeds and seeds on the 12 training roads, driven as asked: not capped at each
    road's reach as `irl.expert_fit.stop_check` caps them (`bench/expert_stop_check_fairness.py`
    drives both)."""
    roads = [str(folder) for folder in scenario_folders(TRAIN_FAMILY, workers=workers)]
    cases = [
        Case(kmh / 3.6, r * len(CHECK_SPEEDS_KMH) + i, road)
        for r, road in enumerate(roads)
        for i, kmh in enumerate(CHECK_SPEEDS_KMH)
    ]
    return outcomes(family12, roads, cases, workers)


def cloning(family12: Path, workers: int) -> pd.DataFrame:
    """`CLONING_CASES` cases on `CLONING_ROADS` new roads of each family of `FAMILIES`."""
    tables = []
    for family, (path, seed, (low, high)) in FAMILIES.items():
        section = {"family": str(path), "n": CLONING_ROADS, "seed": seed}
        roads = [str(folder) for folder in scenario_folders(section, workers=workers)]
        starts = np.random.default_rng(seed).uniform(low, high, CLONING_CASES) / 3.6
        cases = [Case(float(v0), 1000 + i, roads[i % len(roads)]) for i, v0 in enumerate(starts)]
        tables.append(outcomes(family12, roads, cases, workers).assign(family=family))
    return pd.concat(tables, ignore_index=True)


def girl_cost(family12: Path) -> list[dict]:
    """GIRL as configs/family.toml runs it (smooth features, the demonstrations' gradients, G(PO)MDP,
    100 bootstrap resamples) on each class's expert: its seconds (scores and solve) and ω."""
    from irl.girl_inputs import girl_inputs
    from irl.reward_fit import fit_girl

    demos, rows = DemoSet.load(family12), []
    for name, kind in CLASSES.items():
        expert = fit_expert(demos, "good", policy_class=kind).policy
        start = time.perf_counter()
        result = fit_girl(girl_inputs(demos, expert, "smooth", "demos"), n_bootstrap=100, seed=0)
        seconds = time.perf_counter() - start
        rows.append({"class": name, "parameters": expert.theta.size, "GIRL s": seconds,
                     "ω": result.weights.round(3).tolist()})  # fmt: skip
    return rows


def _summary(table: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """Successes, cases, success % and roads with every case a success, per group."""
    groups = table.groupby(by, sort=False)
    roads = table.groupby([*by, "road"], sort=False)["success"].all().groupby(by, sort=False)
    return pd.DataFrame(
        {"successes": groups["success"].sum(), "cases": groups.size(),
         "success %": 100 * groups["success"].mean(),
         "roads all passed": roads.sum().astype(int).astype(str) + "/" + roads.size().astype(str)}
    ).reset_index()  # fmt: skip


def main() -> None:
    from apprentice.report.blocks import markdown_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--shipped", type=Path, required=True)
    parser.add_argument("--family12", type=Path, required=True)
    parser.add_argument("--family50", type=Path, required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    r2 = held_out_r2(args.shipped, args.seed) + held_out_r2(args.family50, args.seed)
    checks, clones = stop_checks(args.family12, args.workers), cloning(args.family12, args.workers)
    girl = girl_cost(args.family12)
    failed = pd.concat([checks.assign(family="stop check"), clones])
    failed = failed[~failed["success"]].drop(columns="success")
    results = {
        "r2": r2, "girl": girl, "stop_check": _summary(checks, ["policy"]).to_dict("records"),
        "cloning": _summary(clones, ["family", "policy"]).to_dict("records"),
        "failed": failed.to_dict("records"),
    }  # fmt: skip
    (HERE / "expert_family.json").write_text(json.dumps(results, indent=1, default=str) + "\n")
    command = (
        f"python bench/expert_family.py --shipped {args.shipped} --family12 {args.family12} "
        f"--family50 {args.family50} --seed {args.seed}"
    )
    lines = [
        "# The expert's policy classes: fit, stop check and behaviour cloning on families",
        "",
        f"`{command}`",
        "",
        f"Held-out R² (a fifth of the good episodes, seed {args.seed}; the spread over seeds "
        f"{args.seed}–{args.seed + SPLITS - 1}) and the full fit's seconds (on 2 shared cores):",
        "",
        markdown_table(pd.DataFrame(r2), digits=3),
        "",
        "GIRL on each class's expert (fitted on the 12 roads; the MLP's on its last layer), as "
        "configs/family.toml runs it (smooth, source demos, 100 bootstrap resamples):",
        "",
        markdown_table(pd.DataFrame(girl), digits=2),
        "",
        "Stop check (30, 45, 60, 70 km/h) on the 12 roads of configs/family.toml, the experts fitted "
        "on their demonstrations:",
        "",
        markdown_table(_summary(checks, ["policy"]), digits=1),
        "",
        f"Behaviour cloning (the same experts, greedy) on {CLONING_CASES} cases on {CLONING_ROADS} "
        "new roads per family:",
        "",
        markdown_table(_summary(clones, ["family", "policy"]), digits=1),
        "",
        "Every failed case:",
        "",
        markdown_table(failed, digits=2),
    ]
    (HERE / "expert_family.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
