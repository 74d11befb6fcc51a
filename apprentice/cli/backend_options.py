"""`--backend` and `--address`: where the commands that run rollout pools run their episodes."""

from __future__ import annotations

import argparse
from typing import Any

from sumo_net.pools import BACKENDS, Backend


def add_backend_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--backend", choices=BACKENDS, help="rollout workers: local processes or Ray actors "
        "(default: the config's [run] backend, else local)",
    )  # fmt: skip
    parser.add_argument(
        "--address", help="with --backend ray: a Ray cluster, ray://HOST:10001 or auto (default: "
        "start Ray on this machine)",
    )  # fmt: skip


def chosen_backend(args: argparse.Namespace, run_section: dict[str, Any] | None = None) -> Backend:
    """The flags' backend (when `args` has them) over the config's `[run]` (`run_section`), checked:
    Ray must be importable for the ray backend."""
    section = run_section or {}
    flag_name, flag_address = getattr(args, "backend", None), getattr(args, "address", None)
    name = flag_name or section.get("backend", "local")
    address = flag_address if flag_address is not None else section.get("address", "")
    backend = Backend(name, address if name == "ray" else "")
    if flag_address is not None and name != "ray":
        Backend(name, flag_address)  # the one-line error: an address without the ray backend
    backend.check()
    return backend
