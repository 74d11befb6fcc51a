"""Road families: 50 roads of configs/families/train.toml built with netconvert into an empty road
cache, then again from the cache (in-process, and as the `apprentice scenario sample` command), and
what a change of road costs the env at reset.

    python bench/road_family.py [--roads 50]     (also a part of `make bench`: bench/run.py)

Run alone, it writes bench/road_family.json and bench/road_family.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sumo_net import StopSignEnv  # noqa: E402
from sumo_net.family import FamilySpec  # noqa: E402
from sumo_net.family_folder import write_family  # noqa: E402

FAMILY = ROOT / "configs" / "families" / "train.toml"
HERE = Path(__file__).resolve().parent


def family_build_seconds(roads: int = 50, workers: int = 2) -> dict[str, float]:
    """Seconds to sample and write `roads` roads: built (empty cache), then cached (library call and
    the whole command, Python's start included)."""
    spec = FamilySpec.load(FAMILY)
    with tempfile.TemporaryDirectory(prefix="bench-family-") as tmp:
        cache, out = Path(tmp) / "cache", Path(tmp) / "family"
        start = time.perf_counter()
        write_family(spec, roads, 0, out, cache, workers)
        first = time.perf_counter() - start
        start = time.perf_counter()
        write_family(spec, roads, 0, out, cache, workers, force=True)
        cached = time.perf_counter() - start
        command = [sys.executable, "-m", "apprentice.cli", "scenario", "sample", str(FAMILY)]
        command += ["--n", str(roads), "--out", str(out), "--cache", str(cache), "--force"]
        start = time.perf_counter()
        subprocess.run(
            command, check=True, capture_output=True, env=dict(os.environ, PYTHONPATH=str(ROOT))
        )
        cli = time.perf_counter() - start
        folders = [
            out / road["folder"] for road in json.loads((out / "family.json").read_text())["roads"]
        ]
        switch = road_switch_ms(folders[:2])
    return {"roads": roads, "first_s": first, "cached_s": cached, "cached_command_s": cli, **switch}


def road_switch_ms(folders: list[Path], resets: int = 300, rounds: int = 3) -> dict[str, float]:
    """Milliseconds per reset of a two-road env staying on one road and alternating between the two
    (the median of `rounds` interleaved blocks of `resets`)."""
    env = StopSignEnv(folders)
    same, switching = [], []
    try:
        for _ in range(rounds):
            for times, road in ((same, lambda i: 0), (switching, lambda i: i % 2)):
                start = time.perf_counter()
                for i in range(resets):
                    env.reset(seed=i, options={"road": road(i)})
                times.append(1000 * (time.perf_counter() - start) / resets)
    finally:
        env.close()
    same_ms, switching_ms = statistics.median(same), statistics.median(switching)
    return {"same_road_reset_ms": same_ms, "switching_reset_ms": switching_ms}


def rows(measured: dict[str, float]) -> list[tuple[str, str, str]]:
    """(measure, value, target) rows for the speed table."""
    n = measured["roads"]
    return [
        (f"road family, {n} roads built with netconvert (s)", f"{measured['first_s']:.1f}", "≤ 30"),
        ("… the same family from the road cache (s)", f"{measured['cached_s']:.2f}", "≤ 1"),
        (
            "… as the `apprentice scenario sample` command, Python's start included (s)",
            f"{measured['cached_command_s']:.2f}",
            "",
        ),
        (
            "env reset on one road / alternating two roads (ms)",
            f"{measured['same_road_reset_ms']:.1f} / {measured['switching_reset_ms']:.1f}",
            "",
        ),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--roads", type=int, default=50)
    args = parser.parse_args()
    measured = family_build_seconds(args.roads)
    lines = ["| measure | value | target |", "|---|---|---|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows(measured)]
    report = "\n".join([
        "## Road families (`python bench/road_family.py`, 2 cores)", "", *lines
    ]) + "\n"  # fmt: skip
    (HERE / "road_family.json").write_text(json.dumps(measured, indent=2) + "\n")
    (HERE / "road_family.md").write_text(report)
    print(report)


if __name__ == "__main__":
    main()
