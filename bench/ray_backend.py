"""The Ray backend against the local pool: the default evaluation batch on a trained run with 2
workers each (2 local processes; 2 actors of a local Ray with 2 CPUs), the same metrics from both,
and the wall times' ratio. Ray starts before the timing, as a cluster already running would
(`ray start --head`); its start is measured apart.

    python bench/ray_backend.py --run runs/shipped     # this piece alone; `make bench` runs it too
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def ray_against_local(trained: Path, out: Path) -> dict[str, Any] | None:
    """Seconds of the default batch on each backend (roads built first, outside the timing), their
    ratio, and whether metrics.csv came out identical; None without Ray."""
    if importlib.util.find_spec("ray") is None:
        return None
    import pandas as pd
    import ray

    from bench.pipeline_cost import evaluation_seconds
    from sumo_net.pools import Backend, use_backend

    evaluation_seconds(trained, 2, out / "warm")  # builds the batch's roads once (cached in the run)
    start = time.perf_counter()
    ray.init(num_cpus=2, include_dashboard=False, logging_level="warning")
    ray_start_s = time.perf_counter() - start
    try:
        local_s, _ = evaluation_seconds(trained, 2, out / "local")
        with use_backend(Backend("ray")):
            ray_s, _ = evaluation_seconds(trained, 2, out / "ray")
    finally:
        ray.shutdown()
    local, remote = (pd.read_csv(out / name / "metrics.csv") for name in ("local", "ray"))
    return {
        "local_s": local_s,
        "ray_s": ray_s,
        "ratio": ray_s / local_s,
        "ray_start_s": ray_start_s,
        "identical": bool(local.equals(remote)),
        "episodes": len(local),
    }


def rows(measured: dict[str, Any] | None) -> list[tuple[str, str, str]]:
    """(measure, value, target) rows for the speed table (none without Ray)."""
    if measured is None:
        return []
    return [
        ("evaluation batch on a local Ray, 2 actors (s)", f"{measured['ray_s']:.1f}", ""),
        ("… Ray / local pool (2 workers each)", f"{measured['ratio']:.2f}", "≤ 1.3"),
        ("… metrics.csv identical to the local pool's", "yes" if measured["identical"] else "NO", "yes"),
        ("… a local Ray's start, once per command (s)", f"{measured['ray_start_s']:.1f}", ""),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, required=True, help="a trained run folder")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="apprentice-bench-ray-") as tmp:
        measured = ray_against_local(args.run, Path(tmp))
    print(json.dumps(measured, indent=2))


if __name__ == "__main__":
    main()
