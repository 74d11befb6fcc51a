"""`apprentice … | head` (issue 18, fault 6): when the reader goes away the command stops quietly with
141 (the code of a process ended by SIGPIPE), as command-line tools do, instead of a traceback."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from sumo_net import DEFAULT_SCENARIO
from tests.conftest import ROOT

COMMANDS = {  # the arguments, and the exit code: argparse itself ignores a failed write of --help
    "help": (["--help"], 0),
    "scenario check": (["scenario", "check", str(DEFAULT_SCENARIO)], 141),
    "scenario check --json": (["scenario", "check", "--json", str(DEFAULT_SCENARIO)], 141),
}


@pytest.mark.parametrize("command", COMMANDS)
def test_a_closed_output_pipe_exits_quietly(command):
    args, code = COMMANDS[command]
    reader, writer = os.pipe()
    os.close(reader)  # the reader has gone before the first write: every write meets EPIPE
    try:
        result = subprocess.run(
            [sys.executable, "-m", "apprentice.cli", *args],
            stdout=writer, stderr=subprocess.PIPE, text=True, timeout=60, check=False,
            env=dict(os.environ, PYTHONPATH=str(ROOT)),
        )  # fmt: skip
    finally:
        os.close(writer)
    assert result.returncode == code
    assert result.stderr == ""
