"""`make train` killed at random moments: does `--resume` end with the same `summary.csv` every time?

One uninterrupted `make train CONFIG=configs/shipped.toml` (the shipped road) into a fresh folder gives
the reference summary. Then,
for each seed, a fresh run is started, killed with SIGKILL at a moment drawn uniformly over the
reference's wall time, and `apprentice train all --resume` finishes it; its `summary.csv` must equal
the reference byte for byte. Writes bench/kill_resume.md and .json.

    python bench/kill_resume.py [--trials 10]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
CONFIG = ROOT / "configs" / "shipped.toml"


def train(run: Path, resume: bool = False) -> subprocess.Popen:
    """`apprentice train all` on configs/shipped.toml into `run`, output discarded."""
    command = [sys.executable, "-m", "apprentice.cli", "train", "all", "--config", str(CONFIG)]
    command += ["--run", str(run), *(["--resume"] if resume else [])]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def finish(process: subprocess.Popen) -> None:
    _, err = process.communicate()
    if process.returncode != 0:
        raise SystemExit(f"train failed ({process.returncode}): {err.decode()[-2000:]}")


def trial(folder: Path, seed: int, wall_s: float, reference: bytes) -> dict:
    """One run killed at a random moment, then resumed; how it compared with the reference."""
    run = folder / f"killed{seed}"
    kill_at = float(np.random.default_rng(seed).uniform(0.5, wall_s))
    process = train(run)
    time.sleep(kill_at)
    killed = process.poll() is None
    if killed:
        os.kill(process.pid, signal.SIGKILL)
    process.wait()
    stages = json.loads((run / "stages.json").read_text()) if (run / "stages.json").exists() else {}
    finish(train(run, resume=True))
    same = (run / "summary.csv").read_bytes() == reference
    return {
        "seed": seed,
        "kill_s": round(kill_at, 1),
        "killed": killed,
        "done_before": list(stages),
        "same": same,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        folder = Path(scratch)
        start = time.perf_counter()
        finish(train(folder / "reference"))
        wall_s = time.perf_counter() - start
        reference = (folder / "reference" / "summary.csv").read_bytes()
        results = [trial(folder, seed, wall_s, reference) for seed in range(args.trials)]
    same = sum(r["same"] for r in results)
    (HERE / "kill_resume.json").write_text(json.dumps({"wall_s": wall_s, "trials": results}, indent=2))
    lines = [
        "# `make train` killed at random moments, then resumed",
        "",
        f"`python bench/kill_resume.py --trials {args.trials}`. Reference run: {wall_s:.0f} s. "
        "Each trial: SIGKILL at a uniform moment of the reference's wall time, then "
        "`apprentice train all --resume`; **same** = its `summary.csv` equals the reference, byte for "
        "byte.",
        "",
        "| seed | killed at (s) | stages done before the kill | same |",
        "|---|---|---|---|",
        *(
            f"| {r['seed']} | {r['kill_s']} | {', '.join(r['done_before']) or '—'} | "
            f"{'✓' if r['same'] else '✗'} |"
            for r in results
        ),
        "",
        f"**{same} of {len(results)}** resumed runs end with the reference `summary.csv`.",
    ]
    (HERE / "kill_resume.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
