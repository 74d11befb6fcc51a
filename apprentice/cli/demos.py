"""`apprentice demos generate|show`: SUMO-expert demonstrations, and a look at any set."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sumo_net.errors import InputError


def parse_speeds(spec: str) -> tuple[float, float]:
    """`"25:70"` → (25, 70) km/h, drawn uniformly; `"60"` → (60, 60), a fixed start."""
    try:
        parts = [float(x) for x in spec.split(":")]
    except ValueError:
        raise InputError(f"--speeds {spec!r}: expected KMH or LO:HI in km/h") from None
    if len(parts) == 1:
        parts *= 2
    if len(parts) != 2 or not 0 < parts[0] <= parts[1]:
        raise InputError(f"--speeds {spec!r}: expected KMH or LO:HI with 0 < LO ≤ HI (km/h)")
    return parts[0], parts[1]


def generate_set(
    scenario_path: str | Path | None,
    style: str,
    episodes: int,
    bad: int,
    speeds_kmh: tuple[float, float],
    seed: int,
    workers: int,
    out: Path,
    append: bool = False,
) -> None:
    """Generate SUMO-expert demonstrations and save (or append) them; prints what it did."""
    from irl.demos.dataset import DemoSet, EpisodeInfo, demo_meta
    from irl.demos.dataset import append as append_to
    from irl.demos.sumo_drivers import BAD_KINDS, clip_rate, generate, plan_episodes, styles
    from sumo_net.env import DEFAULT_SCENARIO
    from sumo_net.rollout import RolloutPool
    from sumo_net.scenario import Scenario

    scenario = Scenario.load(scenario_path or DEFAULT_SCENARIO)
    known = styles(scenario)
    if style not in known:
        raise InputError(
            f"{scenario.route_files[0]}: no style {style!r} "
            f"(vTypes style_<name>: {', '.join(sorted(known)) or 'none'})"
        )
    if not 0 <= bad <= episodes:
        raise InputError("--bad must be between 0 and --episodes")
    plan = plan_episodes(str(scenario.folder), style, episodes, bad, speeds_kmh, seed)
    start = time.perf_counter()
    with RolloutPool(workers) as pool:
        trajectories = generate(plan, pool, progress=f"demos ({style})")
    elapsed = time.perf_counter() - start
    infos = [
        EpisodeInfo("sumo", e.style, "bad" if e.bad_kind else "good", e.bad_kind, e.case.seed)
        for e in plan
    ]
    meta = demo_meta(scenario, pool.step_length, ["apprentice", *sys.argv[1:]])
    demos = DemoSet.from_trajectories(trajectories, infos, meta)
    if append:
        saved = append_to(out, demos)
    else:
        demos.save(out)
        saved = demos
    counts = ", ".join(f"{kind} {sum(e.bad_kind == kind for e in plan)}" for kind in BAD_KINDS)
    print(
        f"wrote {out}: {saved.n_episodes} episodes, {len(saved.rows)} rows (this run: {len(demos.rows)} "
        f"rows in {elapsed:.1f} s; bad: {counts}); "
        f"pedal clipping rate {100 * clip_rate(trajectories):.2f} %"
    )


def _generate(args: argparse.Namespace) -> None:
    generate_set(
        args.scenario,
        args.style,
        args.episodes,
        args.bad,
        parse_speeds(args.speeds),
        args.seed,
        args.workers,
        args.out,
        append=args.append,
    )


def _show(args: argparse.Namespace) -> None:
    from irl.demos.dataset import DemoSet
    from irl.demos.summary import plot, summary

    demos = DemoSet.load(args.set)
    table = summary(demos)
    with_units = table.rename(
        columns={
            "stop_m_mean": "stop mean (m)",
            "stop_m_min": "min (m)",
            "stop_m_max": "max (m)",
            "peak_overspeed_pct": "peak over (%)",
            "peak_abs_a": "peak |a| (m/s²)",
            "success_rate": "success",
        }
    )
    print(
        f"{args.set}: {demos.n_episodes} episodes, {len(demos.rows)} rows, step {demos.step_length:g} s"
    )
    print(with_units.to_string(index=False, float_format=lambda x: f"{x:.2f}"))
    if args.plot is not None:
        print(f"plot: {plot(demos, args.plot)}")


def add_commands(demos_commands) -> None:
    """Register `generate` and `show` on the `demos` command's sub-parsers."""
    gen = demos_commands.add_parser("generate", help="SUMO-expert demonstrations in a driving style")
    gen.add_argument("--scenario", type=Path, help="scenario folder (default: the shipped road)")
    gen.add_argument("--style", default="normal", help="a style_<name> vType of the scenario")
    gen.add_argument("--episodes", type=int, default=150, help="episodes in all (the paper: 150)")
    gen.add_argument("--bad", type=int, default=30, help="of which deliberately bad (the paper: 30)")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--speeds", default="25:70", help="initial speeds, KMH or LO:HI km/h")
    gen.add_argument("--workers", type=int, default=2, help="worker processes")
    gen.add_argument("--out", type=Path, required=True, help="demonstration CSV to write")
    gen.add_argument("--append", action="store_true", help="add to --out instead of replacing it")
    gen.set_defaults(run=_generate)
    show = demos_commands.add_parser("show", help="summary per style and label, and a plot")
    show.add_argument("set", type=Path, help="demonstration CSV")
    show.add_argument("--plot", type=Path, help="PNG of speed and acceleration over distance")
    show.set_defaults(run=_show)
