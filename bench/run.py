"""`make bench`: the project's speed figures, measured side by side in one run, as ratios.

First the shipped road's pipeline (`make train CONFIG=configs/shipped.toml`, `bench/pipeline_cost.py`)
runs into a temporary run folder (its stage times are the first figures);
its policies and reward then serve the rest: the env with a constant pedal and with the trained DDPG
acting against a raw libsumo loop, resets, rollout-pool and evaluation-batch scaling, the evaluation
batch on a local Ray against the local pool (when Ray is installed; `bench/ray_backend.py`), GIRL and
the MLE fit, a road family built with netconvert and from its cache (`bench/road_family.py`), DDPG's
update and training env steps/s (`bench/ddpg_speed.py`), REINFORCE
against DDPG to convergence (3 seeds), and our DDPG against Stable-Baselines3's (3 seeds,
when the `bench` extra is installed; `bench/sb3_compare.py`). Writes bench/results.json and
bench/results.md (the tables that docs/performance.md describes). About 10 minutes on 2 cores.

    python bench/run.py [--seeds 0 1 2] [--no-sb3]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import platform
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.env_speed import (
    env_steps_per_second,
    pool_episodes_per_second,
    raw_steps_per_second,
    reinforce_iteration_seconds,
    reset_drift,
    traci_steps_per_second,
    vector_steps_per_second,
)

HERE = Path(__file__).resolve().parent
# Spawned rollout workers import this module again: what it imports at the top (the env, libsumo) is
# paid once per worker in every timing below, so the pipeline's modules (pandas, scipy, torch) are
# imported inside `main`.


def scaling_rows(
    name: str, unit: str, measured: dict[str, float], key: str, digits: int
) -> list[tuple[str, str, str]]:
    """The 1-worker, 2-worker and speed-up rows of one parallel measurement (`key`_1_worker, ...)."""
    one, two = measured[f"{key}_1_worker"], measured[f"{key}_2_workers"]
    return [
        (f"{name}, 1 worker ({unit})", f"{one:.{digits}f}", ""),
        (f"{name}, 2 workers ({unit})", f"{two:.{digits}f}", ""),
        (f"{name}, 2 workers / 1", f"{measured['speedup']:.2f}", "≥ 1.7"),
    ]


def speed_rows(results: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(measure, value, target) rows of the speed table."""
    from bench.ddpg_speed import rows as ddpg_speed_rows
    from bench.ray_backend import rows as ray_rows
    from bench.road_family import rows as road_family_rows

    env, pool, drift = results["env"], results["rollout_pool"], results["resets"]
    it, ev, girl = results["reinforce_iteration"], results["evaluation_batch"], results["girl"]
    return [
        ("env steps/s, constant pedal (resets included)", f"{env['env_steps_per_s']:,.0f}", "≥ 15,000"),
        ("env steps/s, the trained DDPG acting", f"{env['ddpg_steps_per_s']:,.0f}", "≥ 15,000"),
        ("raw libsumo loop, same calls", f"{env['raw_libsumo_steps_per_s']:,.0f}", ""),
        ("env steps/s on TraCI (a process's second env)", f"{env['traci_steps_per_s']:,.0f}", ""),
        ("vector env car-steps/s, N = 64, constant pedal", f"{env['vector_64_steps_per_s']:,.0f}", ""),
        ("vector env (N = 64) / env, one core", f"{env['vector_ratio']:.2f}", "≥ 3"),
        ("env / raw (constant pedal)", f"{env['ratio']:.2f}", "≥ 0.5"),
        ("env with DDPG / raw", f"{env['ddpg_ratio']:.2f}", "≥ 0.5"),
        *scaling_rows("rollout pool", "episodes/s", pool, "episodes_per_s", 1),
        ("resets/s, first 500 of 3000", f"{drift['first_per_s']:.0f}", ""),
        ("resets/s, last 500 of 3000", f"{drift['last_per_s']:.0f}", "no slow-down"),
        (
            "memory after 500 → 3000 resets (MiB)",
            f"{drift['rss_first_mib']:.0f} → {drift['rss_last_mib']:.0f}",
            "no leak",
        ),
        *scaling_rows("REINFORCE iteration (50 episodes)", "s", it, "seconds", 3),
        *scaling_rows("evaluation batch (default, 4 policies)", "s", ev, "seconds", 1),
        ("… its episodes alone, 2 workers / 1", f"{ev['episodes_speedup']:.2f}", ""),
        *ray_rows(results.get("ray_backend")),
        ("MLE expert fit, default demos (s)", f"{girl['mle_fit_s']:.2f}", ""),
        (
            f"GIRL, default demos ({girl['girl_1x']['steps']:,} steps) (s)",
            f"{girl['girl_1x']['seconds']:.3f}",
            "< 1",
        ),
        (
            f"GIRL, ten times that ({girl['girl_10x']['steps']:,} steps) (s)",
            f"{girl['girl_10x']['seconds']:.3f}",
            "",
        ),
        (
            "GIRL with 100 bootstrap resamples, default demos (s)",
            f"{girl['girl_bootstrap_100_s']:.2f}",
            "< 10",
        ),
        *road_family_rows(results["road_family"]),
        *ddpg_speed_rows(results["ddpg_speed"]),
        *sb3_rows(results.get("sb3")),
    ]


def sb3_rows(sb3: dict[str, Any] | None) -> list[tuple[str, str, str]]:
    """Our DDPG's training env steps/s and SB3's under the same settings (`bench/sb3_compare.py`'s
    medians), if that comparison ran."""
    if sb3 is None:
        return []
    ours, theirs = sb3["summary"]["ours"]["steps_per_s"], sb3["summary"]["sb3"]["steps_per_s"]
    return [
        ("DDPG env steps/s while training, ours (paper's reward, median)", f"{ours:,.0f}", "≥ 2,500"),
        ("… Stable-Baselines3's DDPG, the same settings", f"{theirs:,.0f}", ""),
    ]


def table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(row) + " |" for row in rows]


CONVERGENCE_HEADER = (
    "seed", "REINFORCE iterations", "env steps", "wall s", "DDPG episodes", "solved at check",
    "training steps", "greedy steps", "all env steps", "wall s",
)  # fmt: skip


def convergence_rows(runs: list[dict[str, Any]]) -> list[tuple[str, ...]]:
    """Per seed and the medians: REINFORCE's and DDPG's env steps (DDPG's: training, greedy from every
    start, and their sum) and each learner's wall time until it stops."""
    rows = []
    for r in runs:
        rf, dd = r["reinforce"], r["ddpg"]
        rows.append((
            str(r["seed"]), str(rf["iterations"]), f"{rf['env_steps']:,}", f"{rf['wall_s']:.1f}",
            str(dd["episodes"]), str(dd["solved_episode"] or "—"), f"{dd['env_steps']:,}",
            f"{dd['greedy_steps']:,}", f"{dd['all_steps']:,}", f"{dd['wall_s']:.1f}",
        ))  # fmt: skip

    def median(algorithm: str, key: str) -> float:
        return statistics.median(r[algorithm][key] for r in runs)

    rows.append((
        "**median**", f"{median('reinforce', 'iterations'):g}",
        f"{median('reinforce', 'env_steps'):,.0f}", f"{median('reinforce', 'wall_s'):.1f}",
        f"{median('ddpg', 'episodes'):g}", "", f"{median('ddpg', 'env_steps'):,.0f}",
        f"{median('ddpg', 'greedy_steps'):,.0f}", f"{median('ddpg', 'all_steps'):,.0f}",
        f"{median('ddpg', 'wall_s'):.1f}",
    ))  # fmt: skip
    return rows


def markdown(results: dict[str, Any]) -> str:
    from apprentice.pipeline import stage_names

    names = stage_names()
    stages = results["make_train"]
    lines = [
        "## Speed",
        "",
        *table(("measure", "value", "target"), speed_rows(results)),
        "",
        "## `make train CONFIG=configs/shipped.toml`, stage by stage (s)",
        "",
        *table(
            (*names, "total"),
            [tuple(f"{stages[s]:.1f}" for s in (*names, "total"))],
        ),
        "",
        "## REINFORCE (from θ_E) against DDPG (from scratch) to convergence, on GIRL's reward",
        "",
        *table(CONVERGENCE_HEADER, convergence_rows(results["convergence"])),
    ]
    if "sb3" in results:
        from bench.sb3_compare import markdown as sb3_markdown

        lines += ["", "## Our DDPG against Stable-Baselines3's (the paper's fixed reward)", ""]
        lines += [sb3_markdown(results["sb3"]["runs"], results["sb3"]["summary"]).rstrip()]
    return "\n".join(lines) + "\n"


def env_figures(trained: Path) -> dict[str, float]:
    """The env against the raw libsumo loop (constant pedal and the trained DDPG acting), on TraCI, and
    the vector env of 64 egos: steps per second and their ratios."""
    from agent.actor import DDPGPolicy
    from apprentice.learners import learner

    env_rate, env_steps = env_steps_per_second(episodes=200)
    ddpg_rate, _ = env_steps_per_second(200, DDPGPolicy.load(trained / learner("ddpg").policy_file))
    raw_rate, _ = raw_steps_per_second(episodes=200)
    traci_rate, _ = traci_steps_per_second(episodes=200)
    vector_rate, _ = vector_steps_per_second(64, steps=2000)
    return {
        "vector_64_steps_per_s": vector_rate,
        "vector_ratio": vector_rate / env_rate,
        "env_steps_per_s": env_rate,
        "ddpg_steps_per_s": ddpg_rate,
        "raw_libsumo_steps_per_s": raw_rate,
        "traci_steps_per_s": traci_rate,
        "ratio": env_rate / raw_rate,
        "ddpg_ratio": ddpg_rate / raw_rate,
        "steps": env_steps,
    }


def worker_figures(trained: Path, tmp: Path) -> dict[str, Any]:
    """The rollout pool, resets over time, a REINFORCE iteration and the default evaluation batch, each
    on 1 and 2 workers where workers apply: the keys `rollout_pool`, `resets`, `reinforce_iteration`,
    `evaluation_batch` of results.json."""
    from bench.pipeline_cost import evaluation_seconds

    one, two = pool_episodes_per_second(1, episodes=600), pool_episodes_per_second(2, episodes=600)
    figures: dict[str, Any] = {
        "rollout_pool": {
            "episodes_per_s_1_worker": one,
            "episodes_per_s_2_workers": two,
            "speedup": two / one,
        }
    }
    figures["resets"] = reset_drift()
    it1, it2 = (reinforce_iteration_seconds(w, trained) for w in (1, 2))
    figures["reinforce_iteration"] = {
        "seconds_1_worker": it1,
        "seconds_2_workers": it2,
        "speedup": it1 / it2,
    }
    out = tmp / "evaluation"
    evaluation_seconds(trained, 2, out)  # builds the batch's roads once (cached in the run)
    (ev1, episodes1), (ev2, episodes2) = (evaluation_seconds(trained, w, out) for w in (1, 2))
    figures["evaluation_batch"] = {
        "seconds_1_worker": ev1,
        "seconds_2_workers": ev2,
        "speedup": ev1 / ev2,
        "episodes_seconds_1_worker": episodes1,
        "episodes_seconds_2_workers": episodes2,
        "episodes_speedup": episodes1 / episodes2,
    }
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--no-sb3", action="store_true", help="skip the Stable-Baselines3 comparison")
    args = parser.parse_args()
    from bench.ddpg_speed import measure as ddpg_speed
    from bench.pipeline_cost import convergence, girl_timing, make_train
    from bench.ray_backend import ray_against_local
    from bench.road_family import family_build_seconds
    from irl.demos.dataset import DemoSet

    results: dict[str, Any] = {
        "machine": {"python": platform.python_version(), "cpu": platform.processor()}
    }
    with tempfile.TemporaryDirectory(prefix="apprentice-bench-") as tmp:
        trained = Path(tmp) / "run"
        results["make_train"] = make_train(trained)
        results["env"] = env_figures(trained)
        results.update(worker_figures(trained, Path(tmp)))
        results["ray_backend"] = ray_against_local(trained, Path(tmp) / "ray")
        results["girl"] = girl_timing(DemoSet.load(trained / "demos.csv"))
        results["road_family"] = family_build_seconds()
        results["ddpg_speed"] = ddpg_speed(rounds=1)
        results["convergence"] = [
            convergence(trained, seed, Path(tmp) / f"seed{seed}") for seed in args.seeds
        ]
    if not args.no_sb3 and importlib.util.find_spec("stable_baselines3") is not None:
        from bench.sb3_compare import compare, summarise

        runs = compare(args.seeds)
        results["sb3"] = {"runs": runs, "summary": summarise(runs)}
    report = markdown(results)
    (HERE / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    (HERE / "results.md").write_text(report)
    print(report)


if __name__ == "__main__":
    main()
