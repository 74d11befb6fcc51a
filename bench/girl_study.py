"""GIRL on the SUMO experts: feature sets × gradient sources, styles, and GIRL's time.

Writes bench/girl_study.md (the tables of the README's reward-learning section) and .json.
Run: `.venv/bin/python bench/girl_study.py` (about a minute on 2 cores).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.pipeline_cost import girl_timing
from irl.demos import DemoSet, EpisodeInfo, demo_meta
from irl.expert import fit_expert
from irl.experts import generate, plan_episodes
from irl.girl_data import fit_girl, girl_inputs
from sumo_net import DEFAULT_SCENARIO, RolloutPool, Scenario

HERE = Path(__file__).resolve().parent


def demo_set(
    pool: RolloutPool, style: str, episodes: int = 150, bad: int = 30, seed: int = 0
) -> DemoSet:
    plan = plan_episodes(str(DEFAULT_SCENARIO), style, episodes, bad, (25.0, 70.0), seed)
    infos = [
        EpisodeInfo("sumo", e.style, "bad" if e.bad_kind else "good", e.bad_kind, e.case.seed)
        for e in plan
    ]
    meta = demo_meta(Scenario.load(DEFAULT_SCENARIO), pool.step_length, ["bench/girl_study.py"])
    return DemoSet.from_trajectories(generate(plan, pool, progress=None), infos, meta)


def describe(result) -> dict:
    return {
        "weights": result.weights.round(3).tolist(),
        "intervals": result.intervals.round(3).tolist(),
        "column_norms": result.column_norms.round(4).tolist(),
        "conditioning": float(result.singular_values[-1] / result.singular_values[0]),
    }


def cell(d: dict) -> str:
    w, iv = d["weights"], d["intervals"]
    return " ".join(f"{x:.3f} [{lo:.3f}, {hi:.3f}]" for x, (lo, hi) in zip(w, iv, strict=True))


def main() -> None:
    results: dict = {"sources": {}, "styles": {}, "timing": {}}
    lines = [
        "## GIRL on the default set (normal style, 150 episodes, 30 bad)",
        "",
        "| features | source | ω (stop, speed, comfort), 5–95 % bootstrap | column norms | σ_n/σ_1 |",
        "|---|---|---|---|---|",
    ]
    with RolloutPool(2) as pool:
        default = demo_set(pool, "normal")
        policy = fit_expert(default, "good").policy
        for features in ("paper", "smooth"):
            for source in ("demos", "rollouts"):
                inputs = girl_inputs(default, policy, features, source, pool=pool)
                d = describe(fit_girl(inputs, n_bootstrap=100))
                results["sources"][f"{features}/{source}"] = d
                norms, conditioning = d["column_norms"], d["conditioning"]
                lines.append(f"| {features} | {source} | {cell(d)} | {norms} | {conditioning:.3f} |")
        lines += [
            "",
            "## Styles (smooth features, demos gradients)",
            "",
            "| style | episodes | ω with 5–95 % bootstrap | σ_min/σ_max |",
            "|---|---|---|---|",
        ]
        sets = {style: demo_set(pool, style) for style in ("normal", "aggressive", "conservative")}
    for style, demos in sets.items():
        for subset in ("good", "all"):
            chosen = demos if subset == "all" else demos.select(demos.episode_table()["label"] == "good")
            policy = fit_expert(chosen, "good" if subset == "good" else "all").policy
            d = describe(fit_girl(girl_inputs(chosen, policy, "smooth", "demos"), n_bootstrap=100))
            results["styles"][f"{style}/{subset}"] = d
            lines.append(f"| {style} | {subset} | {cell(d)} | {d['conditioning']:.3f} |")
    lines += ["", "Separable pairs (disjoint intervals on at least one weight):", ""]
    for subset in ("good", "all"):
        names = ["normal", "aggressive", "conservative"]
        for i, a in enumerate(names):
            for b in names[i + 1 :]:
                ia = np.array(results["styles"][f"{a}/{subset}"]["intervals"])
                ib = np.array(results["styles"][f"{b}/{subset}"]["intervals"])
                disjoint = [k for k in range(3) if ia[k, 1] < ib[k, 0] or ib[k, 1] < ia[k, 0]]
                lines.append(
                    f"- {subset}: {a} vs {b}: {'yes, on ' + str(disjoint) if disjoint else 'no'}"
                )
    timing = girl_timing(default)
    results["timing"] = {f"{scale}x": timing[f"girl_{scale}x"] for scale in (1, 10)}
    lines += ["", "## GIRL's time (no bootstrap)", "", "| steps | seconds |", "|---|---|"]
    lines += [f"| {t['steps']:,} | {t['seconds']:.3f} |" for t in results["timing"].values()]
    (HERE / "girl_study.md").write_text("\n".join(lines) + "\n")
    (HERE / "girl_study.json").write_text(json.dumps(results, indent=2) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
