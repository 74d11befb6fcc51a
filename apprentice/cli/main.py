"""The `apprentice` command line: one command, subcommands per stage.

Bad input (a broken file, an unknown option, a bad value) prints one line and exits with code 2.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

from apprentice.cli import demos as demos_cli
from apprentice.cli import demos_import
from apprentice.cli import evaluate as evaluate_cli
from apprentice.cli import features as features_cli
from apprentice.cli import irl as irl_cli
from sumo_net.errors import InputError

EXIT_BAD_INPUT = 2


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (and exit code 2), like every other bad input."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


Command = Callable[[argparse.Namespace], int | None]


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


def _train(args: argparse.Namespace) -> None:
    from apprentice.pipeline import STAGES, train

    stages = list(STAGES) if args.stage == "all" else [args.stage]
    train(args.config, stages, run_dir=args.run_dir, resume=args.resume, force=args.force)


def _validate(args: argparse.Namespace) -> None:
    from apprentice.round_trips import validate

    budgets = {"round_trip_iterations": args.round_trip_iterations, "samples": args.samples}
    validate(
        args.out,
        iterations=args.iterations,
        seed=args.seed,
        workers=args.workers,
        **{name: value for name, value in budgets.items() if value is not None},
    )


def build_parser() -> Parser:
    parser = Parser(prog="apprentice", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, parser_class=Parser)

    scenario = commands.add_parser("scenario", help="build and check SUMO scenarios")
    scenario_commands = scenario.add_subparsers(dest="action", required=True, parser_class=Parser)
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
    build.add_argument("--force", action="store_true", help="replace OUT if it exists")
    build.set_defaults(run=_scenario_build)
    check = scenario_commands.add_parser("check", help="print what a scenario holds")
    check.add_argument("path", type=Path, help="scenario folder or .sumocfg")
    check.add_argument("--json", action="store_true", help="print JSON")
    check.set_defaults(run=_scenario_check)

    demos = commands.add_parser("demos", help="make and inspect demonstration sets")
    demos_commands = demos.add_subparsers(dest="action", required=True, parser_class=Parser)
    demos_cli.add_commands(demos_commands)
    demos_import.add_command(demos_commands)

    from apprentice.cli.drive import add_command as add_drive  # drive imports Parser from here

    add_drive(commands)

    from apprentice.pipeline import DEFAULT_CONFIG, STAGES

    train = commands.add_parser("train", help="the pipeline: demos → policy → girl → reinforce → ddpg")
    train.add_argument("stage", nargs="?", default="all", choices=["all", *STAGES])
    train.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="TOML config")
    train.add_argument("--run", dest="run_dir", type=Path, help="run folder (default runs/<run.name>)")
    train.add_argument("--resume", action="store_true", help="continue REINFORCE/DDPG from checkpoints")
    train.add_argument("--force", action="store_true", help="rerun stages even if unchanged")
    train.set_defaults(run=_train)

    check_al = commands.add_parser("validate", help="reward and behaviour round trips of the method")
    check_al.add_argument(
        "--out", type=Path, default=Path("runs/validate"), help="folder for the tables"
    )
    check_al.add_argument(
        "--iterations", type=int, default=60, help="behaviour round trip: REINFORCE iterations at most"
    )
    check_al.add_argument(
        "--round-trip-iterations",
        type=int,
        help="reward round trip: REINFORCE iterations, all run (default 300)",
    )
    check_al.add_argument(
        "--samples", type=int, help="reward round trip: episodes GIRL gets (default 5000)"
    )
    check_al.add_argument("--seed", type=int, default=0)
    check_al.add_argument("--workers", type=int, default=2)
    check_al.set_defaults(run=_validate)

    irl = commands.add_parser("irl", help="learn the reward: expert policy, features, GIRL")
    irl_commands = irl.add_subparsers(dest="action", required=True, parser_class=Parser)
    irl_cli.add_commands(irl_commands)
    features_cli.add_command(irl_commands)
    evaluate_cli.add_commands(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of `apprentice`; returns the exit code.

    When the reader of the output goes away (`apprentice … | head`), the command stops quietly with
    the code of a process ended by SIGPIPE (141), as command-line tools do.
    """
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exit_:  # --help, or a usage error already printed as one line
            code = int(exit_.code or 0)
        else:
            try:
                code = int(args.run(args) or 0)
            except InputError as error:
                print(f"apprentice: {error}", file=sys.stderr)
                code = EXIT_BAD_INPUT
            except KeyboardInterrupt:
                print("apprentice: interrupted", file=sys.stderr)
                code = 130
        sys.stdout.flush()  # here, so that a reader gone is caught below rather than at exit
    except BrokenPipeError:
        # Python's documented recipe: stdout to devnull, so that the flush at exit does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 128 + signal.SIGPIPE
    return code


if __name__ == "__main__":
    sys.exit(main())
