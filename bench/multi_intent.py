"""Multi-intent GIRL without labels on mixed SUMO sets (issue 29): do the drivers' intentions follow
their true styles?

Per seed: a mixed set of 3 styles × `--drivers` drivers × `--episodes` episodes (each driver one draw
of its style's SUMO parameters, `irl.demos.generate.MixedSpec`, the shipped road, 25–70 km/h, no bad
episodes); then, per feature set, `apprentice irl cluster`'s service (`irl.intent_fit.cluster`: each
driver's linear expert, `--rollouts` rollouts of it, Σ-GIRL's EM with K chosen by BIC over 1..6, 100
bootstrap resamples). The `style` column is read here only, to score the result:

- ARI: the adjusted Rand index of the drivers' intentions against their true styles (target ≥ 0.9 on
  every seed);
- stop order: each intention labelled by the majority style of its drivers; the stop weights must
  order as the labelled styles' ω do (aggressive > normal > conservative: `bench/reward_optimum.md`,
  GIRL on 150 demonstrations of one style);
- optimum: each intention's exact optimum (`agent.planner.plan`, γ 0.995) driven from 30–70 km/h,
  its style metrics against each style's demonstrations in the set (medians, in units of the pooled
  within-style spread): closest to its own style?
- cost: the clustering (EM over K = 1..6 and the bootstrap) in seconds, target ≤ 30 s for 30 drivers
  on 2 cores; the gradients (fits and rollouts) apart.

    python bench/multi_intent.py [--seeds 0 1 2] [--drivers 10] [--episodes 10] [--rollouts 100]
        [--features stop,progress,comfort smooth] [--workers 2] [--k 3 --name multi_intent_k3]
        [--constants intention --likelihood girl+constants --criterion BIC]
        [--rules stop=1,overspeed_linear=2]

`--constants intention`: each intention its own constants (b_c, d*, cruise share) and ω
(`irl.multi_intent_constants`); each intention's optimum is then driven under its own constants.
Each driver's expert and rollout terms are cached under runs/bench_multi_intent/ (pickle, keyed by
seed, features, rollouts), so a second likelihood or criterion reuses them.

Writes bench/multi_intent.md and bench/multi_intent.json (or bench/<name>.*).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.reward_terms import optimum_drives  # noqa: E402
from bench.reward_test_roads import per_case  # noqa: E402

HERE = Path(__file__).resolve().parent
STYLES = ("aggressive", "normal", "conservative")
"""In the order of the labelled styles' stop weight, largest first."""
SPEEDS_KMH = (30.0, 40.0, 50.0, 60.0, 70.0)
WORK = ROOT / "runs" / "bench_multi_intent"
DRIVERS, EPISODES, ROLLOUTS = 10, 10, 100
"""The issue's set: drivers per style, episodes per driver, rollouts per driver's expert."""


def mixed_set(seed: int, drivers: int, episodes: int, work: Path, workers: int) -> Path:
    """The seed's mixed set (made once, kept under `work`)."""
    from irl.demos.generate import MixedSpec, generate_demos

    path = work / f"mixed_{drivers}x{episodes}_{seed}.csv"
    if not path.is_file():
        spec = MixedSpec(styles=STYLES, drivers=drivers, episodes=episodes, seed=seed)
        generate_demos(spec, workers, path, ["bench/multi_intent.py"])
    return path


def style_metrics(path: Path) -> dict[str, pd.DataFrame]:
    """Each true style's demonstrations' style metrics (episodes, metrics)."""
    from irl.demos.dataset import DemoSet

    demos = DemoSet.load(path)
    styles = demos.episode_table()["style"].to_numpy()
    frame = per_case(demos.trajectories())
    return {style: frame[styles == style].reset_index(drop=True) for style in STYLES}


def truth_of(path: Path) -> dict[str, str]:
    """driver id → true style (the scorer's, never the clustering's)."""
    from irl.demos.dataset import DemoSet

    table = DemoSet.load(path).episode_table()
    return dict(zip(table["driver"].astype(str), table["style"], strict=True))


def closest_style(reward, references: dict[str, pd.DataFrame], pool) -> tuple[str, dict]:
    """The style whose demonstrations' medians are nearest the optimum's (pooled-spread units)."""
    from sumo_net.env import DEFAULT_SCENARIO
    from sumo_net.ranges import KMH
    from sumo_net.rollout import Case

    cases = [Case(v * KMH, seed=i, scenario=str(DEFAULT_SCENARIO)) for i, v in enumerate(SPEEDS_KMH)]
    mine = per_case(optimum_drives(reward, cases, pool)).median()
    medians = {s: f.median() for s, f in references.items()}
    spread = np.sqrt(pd.concat([(f - f.median()) ** 2 for f in references.values()]).mean())
    distance = {s: float(np.linalg.norm((mine - m) / spread)) for s, m in medians.items()}
    return min(distance, key=distance.get), mine.round(3).to_dict()


def score(summary: dict, truth: dict[str, str], references: dict, pool) -> dict:
    """ARI, the stop order, each intention's majority style and its optimum's closest style."""
    from irl.cluster_agreement import adjusted_rand_index
    from irl.demo_constants import MEASURED
    from irl.reward import Reward
    from irl.reward_config import RewardConfig

    drivers = summary["drivers"]
    found = [d["intention"] for d in drivers]
    styles = [truth[d["driver"]] for d in drivers]
    rows = []
    for k, intention in enumerate(summary["intentions"]):
        mine = [s for f, s in zip(found, styles, strict=True) if f == k]
        majority = Counter(mine).most_common(1)[0][0]
        reward = Reward(np.array(list(intention["weights"].values())), _spec(intention["feature_set"]),
                        RewardConfig.from_dict(intention["reward_config"]))  # fmt: skip
        closest, medians = closest_style(reward, references, pool)
        rows.append({
            "intention": k, "style": majority, "drivers": dict(Counter(mine)),
            "weights": intention["weights"], "intervals": intention["intervals"],
            "constants": {n: intention["reward_config"][n] for n in MEASURED},
            "closest": closest, "optimum": medians,
        })  # fmt: skip
    return {
        "ari": adjusted_rand_index(found, styles),
        "k": summary["k"],
        "criterion": summary["criterion"],
        "criterion_values": summary["criterion_values"],
        "dispersion": summary["dispersion"],
        "stop_order_holds": stop_order_holds(rows),
        "optimum_closest_holds": all(r["closest"] == r["style"] for r in rows),
        "intentions": rows,
        "seconds": summary["seconds"],
    }


def stop_order_holds(rows: list[dict]) -> bool:
    """Every style present, and every pair of intentions of different majority styles orders its stop
    weights as the labelled styles' ω do (`STYLES`, largest first)."""
    rank = {style: i for i, style in enumerate(STYLES)}
    if {r["style"] for r in rows} != set(STYLES):
        return False
    return all(
        a["weights"]["stop"] > b["weights"]["stop"]
        for a in rows
        for b in rows
        if rank[a["style"]] < rank[b["style"]]
    )


def _spec(feature_set):
    return feature_set if isinstance(feature_set, str) else tuple(feature_set)


def run(args: argparse.Namespace, command: str) -> list[dict]:
    """Every seed × feature set: the set, the clustering and its scores (the report rewritten after
    each, so that a long run leaves what it measured)."""
    from irl.intent_fit import ClusterSettings, clustering
    from sumo_net.pools import make_pool

    results = []
    for seed in args.seeds:
        path = mixed_set(seed, args.drivers, args.episodes, WORK, args.workers)
        truth, references = truth_of(path), style_metrics(path)
        for features in args.features:
            spec = features if "," not in features else tuple(features.split(","))
            settings = ClusterSettings(spec, "rollouts", args.rollouts, k=args.k, seed=seed,
                                       constants=args.constants, likelihood=args.likelihood,
                                       criterion=args.criterion, rules=args.rules)  # fmt: skip
            units, constants, seconds = cached_gradients(path, settings, args.workers)
            summary = clustering(units, settings, seconds, constants)
            with make_pool(args.workers) as pool:
                scored = score(summary, truth, references, pool)
            results.append(
                {
                    "seed": seed,
                    "features": features,
                    "command": command,
                    "constants": args.constants,
                    "likelihood": args.likelihood,
                    "rules": args.rules,
                    **scored,
                }
            )
            write_report(results, command, head_commit(), args.name)
            print(seed, features, {k: scored[k] for k in ("ari", "k", "stop_order_holds",
                  "optimum_closest_holds", "seconds")}, flush=True)  # fmt: skip
    return results


def cached_gradients(path: Path, settings, workers: int) -> tuple:
    """`irl.intent_fit.gradients` of the set (units, constants' values, seconds), cached under
    `WORK` by seed, features, source and rollouts (the constants' values always kept)."""
    import pickle
    from dataclasses import replace

    from irl.intent_fit import gradients
    from sumo_net.files import atomic_write

    spec = settings.features if isinstance(settings.features, str) else "+".join(settings.features)
    cache = WORK / f"units_{path.stem}_{spec}_{settings.source}_{settings.rollouts}.pkl"
    if cache.is_file():
        return pickle.loads(cache.read_bytes())
    found = gradients(path, replace(settings, constants="intention"), workers)
    atomic_write(cache, lambda f: pickle.dump(found, f), binary=True)
    return found


def labelled_units(seed: int, features, workers: int) -> tuple[list, list[str]]:
    """Seed's mixed set (`DRIVERS` drivers × `EPISODES` episodes a style) as `IntentUnit`s with their
    constants, and each driver's true style (read for scoring only)."""
    from irl.intent_fit import ClusterSettings
    from irl.multi_intent_constants import IntentUnit

    path = mixed_set(seed, DRIVERS, EPISODES, WORK, workers)
    settings = ClusterSettings(features, "rollouts", ROLLOUTS, seed=seed, constants="intention")
    terms, constants, _ = cached_gradients(path, settings, workers)
    truth = truth_of(path)
    units = [IntentUnit(u, c) for u, c in zip(terms, constants, strict=True)]
    return units, [truth[u.driver] for u in terms]


def head_commit() -> str:
    """The checkout's commit (short)."""
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          cwd=ROOT, check=False).stdout.strip()  # fmt: skip


def write_report(results: list[dict], command: str, commit: str, name: str = "multi_intent") -> None:
    """bench/<name>.md (the table, dated, with the commit measured at) and bench/<name>.json."""
    from apprentice.report.blocks import markdown_table

    (HERE / f"{name}.json").write_text(json.dumps(results, indent=1, default=float) + "\n")
    rows = []
    for r in results:
        for i in r["intentions"]:
            weights = " · ".join(f"{w:.3f}" for w in i["weights"].values())
            stop = (i["intervals"] or {}).get("stop", [np.nan, np.nan])
            rows.append({
                "seed": r["seed"], "features": r["features"], "likelihood": r.get("likelihood", "girl"),
                "K": r["k"], "ARI": r["ari"],
                "φ": r["dispersion"], "intention": i["intention"], "majority style": i["style"],
                "its drivers' styles": ", ".join(f"{s} {n}" for s, n in i["drivers"].items()),
                "ω": weights, "stop 5–95 %": f"[{stop[0]:.3f}, {stop[1]:.3f}]",
                "b_c, d*, cruise": " · ".join(f"{c:.2f}" for c in i.get("constants", {}).values()),
                "optimum closest to": i["closest"],
                "stop order": r["stop_order_holds"], "clustering s": r["seconds"]["clustering"],
                "clustering CPU s": r["seconds"]["clustering_cpu"],
                "gradients s": r["seconds"]["gradients"],
            })  # fmt: skip
    text = [
        "# Multi-intent GIRL on mixed SUMO sets (issue 29)", "",
        f"`{command}` — {time.strftime('%Y-%m-%d')}, commit {commit}, 2 cores (the load: "
        "docs/multi_intent.md, where each run's is given). Method and targets: the docstring of "
        "`bench/multi_intent.py` and "
        "[docs/multi_intent.md](../docs/multi_intent.md).", "",
        markdown_table(pd.DataFrame(rows)), "",
    ]  # fmt: skip
    (HERE / f"{name}.md").write_text("\n".join(text))


def main() -> None:
    from apprentice.cli.irl import _add_intention_constants

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--drivers", type=int, default=DRIVERS, help="drivers per style")
    parser.add_argument("--episodes", type=int, default=EPISODES, help="episodes per driver")
    parser.add_argument("--rollouts", type=int, default=ROLLOUTS, help="rollouts per driver's expert")
    parser.add_argument("--features", nargs="+", default=["stop,progress,comfort", "smooth"])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--k", type=int, help="K given (default: chosen by BIC)")
    _add_intention_constants(parser)  # irl cluster's --constants, --likelihood, --rules, --criterion
    parser.add_argument("--name", default="multi_intent", help="bench/<name>.md and .json")
    parser.add_argument(
        "--report-only", action="store_true",
        help="rebuild bench/multi_intent.md from bench/multi_intent.json (scores recomputed)",
    )  # fmt: skip
    parser.add_argument("--measured-at", help="with --report-only: the commit the JSON was measured at")
    args = parser.parse_args()
    if args.report_only:
        results = json.loads((HERE / f"{args.name}.json").read_text())
        for r in results:
            r["stop_order_holds"] = stop_order_holds(r["intentions"])
            r["optimum_closest_holds"] = all(i["closest"] == i["style"] for i in r["intentions"])
        command = results[0].get("command", "python bench/multi_intent.py")
        write_report(results, command, args.measured_at or head_commit(), args.name)
        return
    run(args, "python bench/multi_intent.py " + " ".join(sys.argv[1:]))


if __name__ == "__main__":
    main()
