"""The default evaluation batch with road batches on the workers' vector envs against one episode at a
time: wall, episode and CPU seconds on 1 and 2 workers, the two paths alternating, and whether their
tables are byte-identical.

    python bench/evaluation_batches.py --run runs/shipped --repeats 3 [--policies sumo,expert]

The single path is the same evaluation with each batch policy wrapped in `OneAtATime` (no
`act_batch`), so both paths run in this checkout on the same machine, back to back. CPU seconds
(this process and its finished workers) are less sensitive to a loaded machine than wall seconds.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

TABLES = ("metrics.csv", "summary.csv", "style_cases.csv", "style.csv")


class OneAtATime:
    """A policy without `act_batch`: the evaluation runs its episodes one at a time."""

    def __init__(self, policy) -> None:
        self.policy = policy

    def __call__(self, obs: np.ndarray, rng: np.random.Generator) -> float:
        return self.policy(obs, rng)


def cpu_seconds() -> float:
    """User + system CPU (s) of this process and of its children that have ended."""
    usage = [resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    return sum(u.ru_utime + u.ru_stime for u in usage)


def timed(run, policies, out: Path, workers: int) -> dict[str, float]:
    """One full evaluation of the default batch: its wall, episode and CPU seconds."""
    from apprentice.evaluation.batch import DEFAULT_BATCH, load_batch
    from apprentice.evaluation.runner import evaluate

    cpu, start = cpu_seconds(), time.perf_counter()
    evaluation = evaluate(run, load_batch(DEFAULT_BATCH), policies, out, workers, full=True)
    wall = time.perf_counter() - start
    return {"wall_s": wall, "episodes_s": evaluation.episodes_s, "cpu_s": cpu_seconds() - cpu}


def compare(
    trained: Path, workers: list[int], repeats: int, names: list[str] | None = None
) -> tuple[list[str], bool]:
    """Markdown rows (medians over `repeats`) per path and worker count, and whether the two paths
    wrote the same tables. `trained` is copied first (its roads are built into the copy); `names`:
    the policies (None: the run's, as `apprentice evaluate`)."""
    from apprentice.evaluation.resolve import load_run, resolve_policies

    with tempfile.TemporaryDirectory(prefix="evaluation-batches-") as tmp:
        shutil.copytree(trained, Path(tmp) / "run")
        run = load_run(Path(tmp) / "run")
        batched, _ = resolve_policies(run, names)
        single = [s if s.policy is None else replace(s, policy=OneAtATime(s.policy)) for s in batched]
        paths = {"road batches": batched, "one at a time": single}
        outs = {name: Path(tmp) / name.replace(" ", "_") for name in paths}
        timed(run, batched, outs["road batches"], 2)  # builds the roads once
        times: dict[tuple[str, int], list[dict[str, float]]] = {}
        for _ in range(repeats):
            for count in workers:
                for name, policies in paths.items():
                    times.setdefault((name, count), []).append(timed(run, policies, outs[name], count))
        same = all(
            (outs["road batches"] / t).read_bytes() == (outs["one at a time"] / t).read_bytes()
            for t in TABLES
        )
    rows = []
    for (name, count), runs in times.items():
        median = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
        rows.append(
            f"| {name} | {count} | {median['wall_s']:.2f} | {median['episodes_s']:.2f} | "
            f"{median['cpu_s']:.2f} |"
        )
    return rows, same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, default=Path("runs/shipped"), help="a trained run folder")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--policies", help="comma-separated (default: the run's, as evaluate's)")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    names = args.policies.split(",") if args.policies else None
    rows, same = compare(args.run, args.workers, args.repeats, names)
    print(
        f"load average (1 min) before: {load:.2f}, after: {os.getloadavg()[0]:.2f}; "
        f"tables byte-identical: {same}\n"
    )
    print("| path | workers | wall (s) | episodes (s) | CPU (s) |")
    print("|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
