"""`apprentice tensorboard --run RUN`: the run's learning curves as TensorBoard event files.

    apprentice tensorboard --run runs/family_rules && tensorboard --logdir runs/

REINFORCE's and DDPG's CSV logs become scalars under `<run>/tensorboard/` (`apprentice.report.
tensorboard`); needs the `tensorboard` extra. A run folder without either log is one line, exit code 2.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from apprentice.cli.commands import help_of


def _tensorboard(args: argparse.Namespace) -> None:
    from apprentice.report.tensorboard import write_curves
    from sumo_net.errors import InputError

    if not args.run_dir.is_dir():
        raise InputError(f"{args.run_dir}: no such run folder")
    for name, folder in write_curves(args.run_dir).items():
        print(f"{name}: {folder}")
    print(f"view: tensorboard --logdir {args.run_dir.parent}")


def add_command(commands: argparse._SubParsersAction) -> None:
    """Register `tensorboard` on the top-level sub-parsers."""
    parser = commands.add_parser("tensorboard", help=help_of("tensorboard"))
    parser.add_argument(
        "--run", dest="run_dir", type=Path, required=True, help="a run folder (runs/<name>)"
    )
    parser.set_defaults(run=_tensorboard)
