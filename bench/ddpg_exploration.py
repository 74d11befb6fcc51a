"""The DDPG exploration study: which change to the paper's Algorithm 1 lets DDPG learn on our pedal.

Every candidate trains for each seed on one fixed reward, by default the paper's ω = (0.5512, 0.1562,
0.2926) on the `paper` features (independent of GIRL), or GIRL's recovered reward (`--reward girl.json`),
with the default config otherwise; two runs at a time, each in its own process (one SUMO per process).
Per run: the episode from which the greedy policy succeeded in 20 consecutive evaluations (`solved`,
`sumo_net.success` from 60 km/h), the first greedy success, episodes and environment steps run, wall
time, and how the final policy does from 30, 50, 60 and 70 km/h (the paper's evaluation range). Writes
`bench/<name>.md` and `bench/<name>.json` (name: `ddpg_exploration`, or `--name`) and prints the table
with the medians over seeds.

    python bench/ddpg_exploration.py                        # all candidates, seeds 0 1 2, 2 processes
    python bench/ddpg_exploration.py --candidates paper small_noise_nstep --seeds 0 1 2 3 4 5
    python bench/ddpg_exploration.py --reward runs/default/girl.json --name ddpg_girl_reward \
        --candidates paper small_noise_nstep girl_gamma --confirm   # DDPG on GIRL's reward: which γ
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np

from agent.ddpg import EXPLORATION_DEFAULT, DDPGConfig, train_ddpg
from irl.reward import Reward
from irl.reward_features import PAPER_WEIGHTS
from sumo_net import Case, StopSignEnv, run_episode, success

HERE = Path(__file__).resolve().parent

CANDIDATES: dict[str, tuple[str, dict[str, Any]]] = {
    "paper": ("Algorithm 1 verbatim: σ₀ = 3, learning once the 15,000-transition memory is full", {
        "exploration": "paper"}),
    "paper_random_starts": ("σ₀ = 3, learning from 2,000 transitions, all episodes from random starts", {
        "exploration": "paper", "learning_starts": 2000, "random_starts": 1.0}),
    "paper_throttle": ("σ₀ = 3, noise never brakes harder than the actor", {
        "exploration": "paper", "noise_side": "throttle"}),
    "paper_nstep": ("σ₀ = 3, 5-step targets", {"exploration": "paper", "n_step": 5}),
    "small_noise": ("σ₀ = 0.1: the memory fills in ~50 episodes, as the paper implies", {
        "exploration": "small_noise"}),
    "small_noise_early": ("σ₀ = 0.1, learning from 2,000 transitions", {
        "exploration": "small_noise", "learning_starts": 2000}),
    "small_noise_nstep": ("σ₀ = 0.1, 5-step targets", {"exploration": "small_noise_nstep"}),
    "small_noise_nstep10": ("σ₀ = 0.1, 10-step targets", {"exploration": "small_noise", "n_step": 10}),
    "nstep_random_starts": ("σ₀ = 0.1, 5-step targets, half the episodes from random starts", {
        "exploration": "small_noise_nstep", "random_starts": 0.5}),
    "girl_gamma": ("σ₀ = 0.1, 5-step targets, γ = 0.995 (GIRL's and REINFORCE's, not Table I's 0.99)", {
        "exploration": "small_noise_nstep", "gamma": 0.995}),
}  # fmt: skip
"""Name → (what changes from the paper, `DDPGConfig` fields)."""

CONFIRM = ("small_noise_nstep", "small_noise_nstep10", "nstep_random_starts")
"""The candidates that solved every seed of the main set, rerun on more seeds before choosing."""

EVALUATION_SPEEDS_KMH = (30, 50, 60, 70)
PAPER_REWARD = Reward(np.array(PAPER_WEIGHTS), "paper")


def run_one(task: tuple[str, int, int, str, Reward]) -> dict[str, Any]:
    """Train one candidate for one seed in this process, then drive its policy from the four speeds."""
    name, seed, max_episodes, root, reward = task
    config = DDPGConfig(seed=seed, max_episodes=max_episodes, **CANDIDATES[name][1])
    started = time.perf_counter()
    result = train_ddpg(config, reward, Path(root) / name / f"seed{seed}", progress=False)
    wall = time.perf_counter() - started
    log = result.log
    successes = log["greedy_success"].to_numpy(dtype=bool)
    env = StopSignEnv()
    try:
        evaluations = {}
        for kmh in EVALUATION_SPEEDS_KMH:
            trajectory = run_episode(env, Case(kmh / 3.6, seed=kmh), result.policy)
            verdict = success(trajectory)
            evaluations[str(kmh)] = {
                "success": verdict.success,
                "return": reward.discounted_return(trajectory, config.gamma),
                "stop_distance": verdict.stop_distance,
                "peak_abs_acceleration": verdict.peak_abs_acceleration,
                "overspeed": verdict.overspeed,
            }
    finally:
        env.close()
    return {
        "candidate": name,
        "seed": seed,
        "solved_episode": result.solved_episode,
        "first_success": int(np.argmax(successes)) + 1 if successes.any() else None,
        "episodes": len(log),
        "env_steps": int(log["steps"].sum() + log["greedy_steps"].sum()),
        "training_steps": int(log["steps"].sum()),
        "wall_s": wall,
        "final_policy": evaluations,
    }


def expert_returns(reward: Reward, girl_json: Path, gammas: set[float]) -> dict[str, float]:
    """The return from 60 km/h, under `reward` at each γ, of the expert beside `girl_json` (if any)."""
    from irl.policy import LinearGaussianPolicy

    path = girl_json.parent / "expert_policy.npz"
    if not path.exists():
        return {}
    env = StopSignEnv()
    try:
        trajectory = run_episode(env, Case(60 / 3.6, seed=60), LinearGaussianPolicy.load(path).greedy())
    finally:
        env.close()
    return {f"{g:g}": reward.discounted_return(trajectory, g) for g in sorted(gammas)}


def median_episode(values: list[int | None]) -> float | None:
    """Median over seeds with 'not solved' (None) counted as later than any episode; None if it is."""
    ranked = sorted(math.inf if v is None else v for v in values)
    middle = ranked[(len(ranked) - 1) // 2 : len(ranked) // 2 + 1]
    value = sum(middle) / len(middle)
    return None if math.isinf(value) else value


def summarise(runs: list[dict[str, Any]], candidates: list[str], seeds: list[int]) -> list[dict]:
    """One row per candidate over these seeds' runs: per-seed solved episodes and the medians."""
    rows = []
    for name in candidates:
        mine = sorted(
            (r for r in runs if r["candidate"] == name and r["seed"] in seeds), key=lambda r: r["seed"]
        )
        final = [e["success"] for r in mine for e in r["final_policy"].values()]
        returns_60 = [r["final_policy"]["60"]["return"] for r in mine]
        rows.append({
            "candidate": name,
            "change": CANDIDATES[name][0],
            "seeds": [r["seed"] for r in mine],
            "solved_per_seed": [r["solved_episode"] for r in mine],
            "median_solved": median_episode([r["solved_episode"] for r in mine]),
            "median_first_success": median_episode([r["first_success"] for r in mine]),
            "solved_runs": sum(r["solved_episode"] is not None for r in mine),
            "final_policy_successes": f"{sum(final)}/{len(final)}",
            "gamma": DDPGConfig(**CANDIDATES[name][1]).gamma,
            "median_return_60": float(np.median(returns_60)),
            "median_env_steps": float(np.median([r["env_steps"] for r in mine])),
            "median_wall_s": float(np.median([r["wall_s"] for r in mine])),
        })  # fmt: skip
    return rows


def table(rows: list[dict[str, Any]]) -> list[str]:
    """Markdown table lines of `summarise`'s rows."""

    def episode(value: float | None) -> str:
        return "—" if value is None else f"{value:g}"

    lines = [
        "| candidate | change from the paper | solved per seed | median solved | median first "
        "success | final policy | return from 60 km/h | median env steps | median wall (s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        per_seed = ", ".join(episode(v) for v in row["solved_per_seed"])
        lines.append(
            f"| `{row['candidate']}` | {row['change']} | {per_seed} | {episode(row['median_solved'])} | "
            f"{episode(row['median_first_success'])} | {row['final_policy_successes']} | "
            f"{row['median_return_60']:.3f} (γ {row['gamma']:g}) | "
            f"{row['median_env_steps']:,.0f} | {row['median_wall_s']:.0f} |"
        )
    return lines


def describe(reward: Reward, source: Path | None) -> str:
    """One phrase naming the study's reward."""
    weights = ", ".join(f"{w:.4g}" for w in reward.weights)
    origin = "the paper's" if source is None else f"GIRL's from `{source}`:"
    return f"{origin} ω = ({weights}) on the `{reward.feature_set}` features"


def markdown(
    rows: list[dict],
    confirmation: list[dict],
    args: argparse.Namespace,
    budget_s: float,
    reward: Reward,
    expert: dict[str, float],
) -> str:
    """The study's report: the main table and the confirmation over more seeds."""
    seeds = ", ".join(map(str, args.seeds))
    lines = [
        "# DDPG exploration study" if args.reward is None else "# DDPG on GIRL's reward",
        "",
        f"Reward: {describe(reward, args.reward)} (σd = {reward.config.sigma_d:g} m); "
        f"γ = {DDPGConfig().gamma:g} unless a candidate sets it. At most {args.max_episodes} "
        "episodes a run, stopping after 20 consecutive greedy successes. **solved**: the episode from "
        "which the greedy policy (from 60 km/h) succeeded 20 times in a row (— = never). **final "
        f"policy**: successes of the last policy from {', '.join(map(str, EVALUATION_SPEEDS_KMH))} "
        f"km/h, over all seeds. **env steps**: training and greedy. Default: `{EXPLORATION_DEFAULT}`. "
        f"Budget: {budget_s / 60:.0f} min, {args.workers} runs at a time on {os.cpu_count()} CPUs. "
        "**return from 60 km/h**: the final policy's discounted return (median over seeds) under the "
        "study's reward at the candidate's γ.",
        "",
        f"## Seeds {seeds}",
        "",
        *table(rows),
    ]
    if expert:
        values = ", ".join(f"{r:.3f} at γ {g}" for g, r in expert.items())
        lines += ["", f"The expert beside the reward (`expert_policy.npz`), from 60 km/h: {values}."]
    if confirmation:
        all_seeds = ", ".join(map(str, sorted({*args.seeds, *args.confirm_seeds})))
        lines += ["", f"## The leading candidates over seeds {all_seeds}", "", *table(confirmation)]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--candidates", nargs="+", choices=list(CANDIDATES), default=list(CANDIDATES))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument(
        "--confirm", nargs="*", choices=list(CANDIDATES), default=list(CONFIRM),
        help="candidates also run for --confirm-seeds (none: skip)",
    )  # fmt: skip
    parser.add_argument("--confirm-seeds", nargs="+", type=int, default=[3, 4, 5])
    parser.add_argument("--max-episodes", type=int, default=300)
    parser.add_argument("--workers", type=int, default=2, help="parallel processes (one env each)")
    parser.add_argument("--keep", type=Path, help="keep the runs' folders here (default: a temp dir)")
    parser.add_argument("--reward", type=Path, help="a girl.json to train on (default: the paper's ω)")
    parser.add_argument("--name", default="ddpg_exploration", help="stem of the files written in bench/")
    args = parser.parse_args()
    reward = PAPER_REWARD if args.reward is None else Reward.from_girl(args.reward)
    root = args.keep or Path(tempfile.mkdtemp(prefix="ddpg-study-"))
    tasks = [(n, s, args.max_episodes, str(root)) for n in args.candidates for s in args.seeds]
    tasks += [(n, s, args.max_episodes, str(root)) for n in args.confirm for s in args.confirm_seeds]
    tasks = [(*task, reward) for task in dict.fromkeys(tasks)]
    started = time.perf_counter()
    runs = []
    with multiprocessing.get_context("spawn").Pool(args.workers) as pool:
        for run in pool.imap_unordered(run_one, tasks):
            runs.append(run)
            final = sum(e["success"] for e in run["final_policy"].values())
            print(
                f"{run['candidate']:>22} seed {run['seed']}: solved {run['solved_episode']}, first "
                f"success {run['first_success']}, {run['episodes']} episodes, {run['wall_s']:.0f} s, "
                f"final policy {final}/{len(EVALUATION_SPEEDS_KMH)}",
                flush=True,
            )
        pool.close()  # let the workers exit (and free their locks) before the pool is torn down
        pool.join()
    budget = time.perf_counter() - started
    if args.keep is None:
        shutil.rmtree(root, ignore_errors=True)
    rows = summarise(runs, args.candidates, args.seeds)
    confirmation = summarise(runs, args.confirm, sorted({*args.seeds, *args.confirm_seeds}))
    gammas = {DDPGConfig(**CANDIDATES[n][1]).gamma for n in args.candidates}
    expert = {} if args.reward is None else expert_returns(reward, args.reward, gammas)
    report = markdown(rows, confirmation, args, budget, reward, expert)
    record = {
        "reward": reward.as_dict(),
        "reward_source": None if args.reward is None else str(args.reward),
        "seeds": args.seeds,
        "confirm_seeds": args.confirm_seeds,
        "max_episodes": args.max_episodes,
        "budget_s": budget,
        "workers": args.workers,
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count()},
        "candidates": {name: {"change": c, "config": kw} for name, (c, kw) in CANDIDATES.items()},
        "expert_return_60": expert,
        "summary": rows,
        "confirmation": confirmation,
        "runs": sorted(runs, key=lambda r: (r["candidate"], r["seed"])),
    }
    (HERE / f"{args.name}.json").write_text(json.dumps(record, indent=2) + "\n")
    (HERE / f"{args.name}.md").write_text(report)
    print(report)


if __name__ == "__main__":
    main()
