"""`apprentice scenario build|check`: write a stop-sign road with netconvert (or rebuild an edited one),
and print what a scenario holds."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sumo_net.errors import InputError


def _scenario_build(args: argparse.Namespace) -> None:
    from sumo_net.build import RoadLayout, build_scenario, parse_limits, rebuild_net

    if args.source is not None:
        if args.out is not None:
            raise InputError("scenario build: give OUT or --from DIR, not both")
        scenario = rebuild_net(args.source)
        print(f"rebuilt {scenario.net_file}")
    else:
        if args.out is None:
            raise InputError("scenario build: give OUT (a new folder) or --from DIR")
        layout = RoadLayout(
            approach=args.approach,
            after=args.after,
            limits=parse_limits(args.limit or ["0:60"]),
            cross_limit=args.cross_limit / 3.6,
            stop_type=args.stop_type,
        )
        scenario = build_scenario(args.out, layout, force=args.force)
        print(f"built {scenario.folder}")
    _print_scenario(scenario)


def _scenario_summary(scenario) -> dict:
    return {
        "scenario": str(scenario.folder),
        "sumocfg": str(scenario.sumocfg),
        "route": list(scenario.route_edges),
        "route_length_m": round(scenario.route_length, 3),
        "stop_line_m": round(scenario.stop.position, 3),
        "stop_junction": scenario.stop.junction,
        "stop_junction_type": scenario.stop.junction_type,
        "stop_link_state": scenario.stop.link_state,
        "limits": [
            {"from_m": round(s.start, 3), "to_m": round(s.end, 3), "kmh": round(s.speed * 3.6, 2)}
            for s in scenario.limits
        ],
        "time_limit_s": scenario.time_limit,
        "vehicle": scenario.vehicle.as_dict(),
    }


def _print_scenario(scenario) -> None:
    summary = _scenario_summary(scenario)
    print(f"  route       {' → '.join(summary['route'])} ({summary['route_length_m']:.1f} m)")
    print(
        f"  stop line   {summary['stop_line_m']:.2f} m from the start "
        f"(junction {summary['stop_junction']}, {summary['stop_junction_type']}, "
        f"link state {summary['stop_link_state']})"
    )
    for segment in summary["limits"]:
        print(
            f"  limit       {segment['kmh']:5.1f} km/h  "
            f"{segment['from_m']:7.1f} – {segment['to_m']:.1f} m"
        )
    print(f"  time limit  {summary['time_limit_s']:g} s")
    for name, value in summary["vehicle"].items():
        print(f"  vehicle     {name:22s} {value:g}")


def _scenario_check(args: argparse.Namespace) -> None:
    from sumo_net.scenario import Scenario

    scenario = Scenario.load(args.path)
    if args.json:
        print(json.dumps(_scenario_summary(scenario), indent=2))
    else:
        print(f"scenario {scenario.folder}")
        _print_scenario(scenario)


def add_commands(commands: argparse._SubParsersAction) -> None:
    """Register `scenario build` and `scenario check` on the top-level sub-parsers."""
    scenario = commands.add_parser("scenario", help="build and check SUMO scenarios")
    scenario_commands = scenario.add_subparsers(dest="action", required=True)
    build = scenario_commands.add_parser(
        "build", help="write a stop-sign scenario folder with netconvert, or rebuild an edited one"
    )
    build.add_argument("out", nargs="?", type=Path, help="the new scenario folder")
    build.add_argument("--from", dest="source", type=Path, help="rebuild DIR's net from its sources")
    build.add_argument("--approach", type=float, default=400.0, help="start → stop line (m)")
    build.add_argument("--after", type=float, default=100.0, help="road after the stop line (m)")
    build.add_argument(
        "--limit", action="append", metavar="POS:KMH",
        help="speed limit from POS (m) on, in km/h; repeat for changes (default 0:60)",
    )  # fmt: skip
    build.add_argument("--cross-limit", type=float, default=50.0, help="crossing road limit (km/h)")
    build.add_argument("--stop-type", choices=["priority_stop", "allway_stop"], default="priority_stop")
    build.add_argument("--force", action="store_true", help="replace OUT if an earlier build made it")
    build.set_defaults(run=_scenario_build)
    check = scenario_commands.add_parser("check", help="print what a scenario holds")
    check.add_argument("path", type=Path, help="scenario folder or .sumocfg")
    check.add_argument("--json", action="store_true", help="print JSON")
    check.set_defaults(run=_scenario_check)
