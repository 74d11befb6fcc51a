"""What the pipeline costs on the shipped road (configs/shipped.toml, so that `make bench` stays the
size it was measured at): the pipeline stage by stage, REINFORCE and DDPG to convergence, GIRL and the
MLE fit, and the evaluation batch on 1 and 2 workers. Used by `bench/run.py` (`make bench`)."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from apprentice.config import load_config
from apprentice.evaluation.batch import DEFAULT_BATCH
from apprentice.pipeline import (
    SHIPPED_CONFIG,
    Run,
    stage_ddpg,
    stage_names,
    stage_reinforce,
    train,
)
from irl.demos.dataset import DemoSet
from irl.expert_fit import fit_expert
from irl.girl import recover
from irl.girl_inputs import GIRL_GAMMA, girl_inputs


def make_train(folder: Path) -> dict[str, float]:
    """The shipped road's pipeline (`make train CONFIG=configs/shipped.toml`) into `folder`: seconds
    per stage and in all."""
    start = time.perf_counter()
    train(SHIPPED_CONFIG, list(stage_names()), run_dir=folder, force=True)
    total = time.perf_counter() - start
    record = json.loads((folder / "stages.json").read_text())
    return {**{stage: record[stage]["seconds"] for stage in stage_names()}, "total": total}


def convergence(trained: Path, seed: int, folder: Path) -> dict[str, Any]:
    """REINFORCE (from θ_E) and DDPG (from scratch) on `trained`'s GIRL reward, with the shipped config's
    settings and this seed: wall time, environment steps and iterations or episodes until each stops.

    REINFORCE stops at its convergence rule; DDPG at its stop rule (`agent.ddpg_stop`) or its maximum.
    DDPG's environment steps are counted in full: its training episodes' (over all egos) and its greedy
    checks' (every start), and their sum.
    """
    from agent.ddpg import DDPGConfig  # torch: imported here, not by every spawned worker
    from agent.ddpg_stop import solved_check

    folder.mkdir(parents=True, exist_ok=True)
    for name in ("girl.json", "expert_policy.npz"):
        shutil.copyfile(trained / name, folder / name)
    config = load_config(SHIPPED_CONFIG)
    config["reinforce"]["seed"] = config["ddpg"]["seed"] = seed
    run = Run(folder, config)
    start = time.perf_counter()
    stage_reinforce(run)
    reinforce_s = time.perf_counter() - start
    start = time.perf_counter()
    stage_ddpg(run)
    ddpg_s = time.perf_counter() - start
    reinforce = pd.read_csv(folder / "reinforce" / "reinforce_log.csv")
    ddpg = pd.read_csv(folder / "ddpg" / "ddpg_log.csv")
    ddpg_config = json.loads((folder / "ddpg" / "config.json").read_text())["ddpg"]
    return {
        "seed": seed,
        "reinforce": {
            "iterations": len(reinforce),
            "env_steps": int(reinforce["steps"].sum()),
            "wall_s": reinforce_s,
            "final_success_rate": float(reinforce["success_rate"].iloc[-1]),
        },
        "ddpg": {
            "episodes": int(ddpg["episodes"].iloc[-1]),
            "checks": len(ddpg),
            "solved_episode": solved_check(
                ddpg.astype({"greedy_start_success": str}).to_dict("records"),
                DDPGConfig.from_dict(ddpg_config),
            ),
            "env_steps": int(ddpg["steps"].sum()),
            "greedy_steps": int(ddpg["greedy_steps"].sum()),
            "all_steps": int(ddpg["steps"].sum() + ddpg["greedy_steps"].sum()),
            "wall_s": ddpg_s,
        },
    }


def girl_timing(demos: DemoSet) -> dict[str, Any]:
    """Seconds of the MLE expert fit and of GIRL (G(PO)MDP) on a demo set and on ten copies of it (the
    same gradients tiled: GIRL's cost grows with the steps, not with their content), and of GIRL with
    100 bootstrap resamples on the set."""
    start = time.perf_counter()
    policy = fit_expert(demos, "good").policy
    fit_s = time.perf_counter() - start
    inputs = girl_inputs(demos, policy, "smooth", "demos")
    timing: dict[str, Any] = {"mle_fit_s": fit_s}
    for scale in (1, 10):
        arrays = [np.concatenate([x] * scale) for x in (inputs.scores, inputs.features, inputs.mask)]
        start = time.perf_counter()
        recover(arrays[0], arrays[1], GIRL_GAMMA, mask=arrays[2])
        seconds = time.perf_counter() - start
        timing[f"girl_{scale}x"] = {"steps": int(arrays[2].sum()), "seconds": seconds}
    start = time.perf_counter()
    recover(inputs.scores, inputs.features, GIRL_GAMMA, mask=inputs.mask, n_bootstrap=100, seed=0)
    timing["girl_bootstrap_100_s"] = time.perf_counter() - start
    return timing


def evaluation_seconds(trained: Path, workers: int, out: Path) -> tuple[float, float]:
    """Wall time of `apprentice evaluate` on `trained` with the default batch (roads already built),
    and of its episodes on the workers alone (the rest is this process's reading and writing)."""
    from apprentice.evaluation.batch import load_batch
    from apprentice.evaluation.resolve import load_run, resolve_policies
    from apprentice.evaluation.runner import evaluate

    run = load_run(trained)
    policies, _ = resolve_policies(run, None)
    start = time.perf_counter()
    evaluation = evaluate(run, load_batch(DEFAULT_BATCH), policies, out, workers, full=True)
    return time.perf_counter() - start, evaluation.episodes_s
