"""Implausible logs at `demos import` (issue 25): a log that parses but cannot be a car on this road
(speeds in km/h read as m/s, speeds 3× what the distances imply, an hour missing, a road longer than
the scenario's) is warned about, one line each naming the file, the line and the column, and still
imported; with `--strict` it is refused: exit 2, one line, nothing written."""

from __future__ import annotations

import json
import subprocess

import pandas as pd
import pytest

from apprentice.cli.main import main as apprentice_main
from irl.demos.dataset import DemoSet, sidecar_path
from irl.demos.log_plausibility import SPEEDOMETER_OVER
from tests.irl.demos.test_log_import import KMH, STOP_MAP, stopping_log
from tests.reliability.helpers import assert_bad_input, snapshot


def kmh_as_ms() -> pd.DataFrame:
    """The 50 km/h stop, its km/h speeds meant to be read as m/s: 180 km/h on a 60 km/h road."""
    return stopping_log()


def three_times() -> pd.DataFrame:
    """The stop's speeds (in km/h) three times what its distances imply."""
    log = stopping_log()
    log["speed_kmh"] *= 3.0
    return log


def hour_gap() -> pd.DataFrame:
    """The stop with an hour missing after its 20th sample."""
    log = stopping_log()
    log.loc[20:, "time_s"] += 3600.0
    return log


def longer_road() -> pd.DataFrame:
    """The stop 500 m further from the line than the shipped road (400 m to the line) reaches."""
    log = stopping_log()
    log["dist_m"] += 500.0
    return log


PROBES = {
    "km/h read as m/s": (kmh_as_ms, "ms", "speed_kmh", "look like kmh"),
    "speed 3x the distance": (three_times, "kmh", "speed_kmh", "speeds integrate to"),
    "an hour-long gap": (hour_gap, "kmh", "time_s", "a gap of 3600"),
    "d_stop beyond the road": (longer_road, "kmh", "dist_m", "beyond the road"),
}
"""log, --speed-unit, the column the warning names, and what it says."""


def run(capsys, log: pd.DataFrame, folder, unit: str, *extra: str) -> subprocess.CompletedProcess:
    """`apprentice demos import` of `log` in this process, as a finished process for the helpers."""
    path = folder / "log.csv"
    log.to_csv(path, index=False)
    argv = ["demos", "import", str(path), "--map", STOP_MAP, "--speed-unit", unit]
    code = apprentice_main([*argv, "--out", str(folder / "demos.csv"), *extra])
    captured = capsys.readouterr()
    return subprocess.CompletedProcess(argv, code, captured.out, captured.err)


@pytest.mark.parametrize("probe", PROBES)
def test_implausible_log_is_imported_with_one_warning_line_naming_it(probe, tmp_path, capsys):
    make, unit, column, says = PROBES[probe]
    result = run(capsys, make(), tmp_path, unit)
    assert result.returncode == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if says in line]
    assert len(warnings) == 1, result.stderr
    assert warnings[0].startswith(f"warning: {tmp_path / 'log.csv'}: line ")
    assert f"column {column} " in warnings[0]
    demos = DemoSet.load(tmp_path / "demos.csv")
    assert demos.n_episodes == 1
    assert any(says in doubt for doubt in demos.meta["import"]["warnings"])


@pytest.mark.parametrize("probe", PROBES)
def test_strict_refuses_an_implausible_log_and_writes_nothing(probe, tmp_path, capsys):
    make, unit, column, says = PROBES[probe]
    line = assert_bad_input(run(capsys, make(), tmp_path, unit, "--strict"), "log.csv", column, says)
    assert "--strict" in line
    assert not (tmp_path / "demos.csv").exists() and not sidecar_path(tmp_path / "demos.csv").exists()


def test_strict_refusal_leaves_a_set_it_would_append_to_as_it_was(tmp_path, capsys):
    assert run(capsys, stopping_log(), tmp_path, "kmh").returncode == 0
    before = snapshot(tmp_path)
    assert_bad_input(run(capsys, kmh_as_ms(), tmp_path, "ms", "--strict", "--append"), "kmh")
    assert snapshot(tmp_path) == before


def test_m_per_s_read_as_km_per_h_is_warned(tmp_path, capsys):
    log = stopping_log()
    log["speed_kmh"] *= KMH  # m/s values, imported as km/h
    result = run(capsys, log, tmp_path, "kmh")
    assert result.returncode == 0 and "look like ms, not kmh" in result.stderr, result.stderr


def test_a_plausible_log_gives_no_warning(tmp_path, capsys):
    """A speedometer reading as high as UN ECE R39 allows (10 % + 4 km/h) is no implausibility."""
    log = stopping_log()
    factor, offset = SPEEDOMETER_OVER
    moving = log["speed_kmh"] > 0.0
    log.loc[moving, "speed_kmh"] = factor * log["speed_kmh"] + offset / KMH
    result = run(capsys, log, tmp_path, "kmh")
    assert result.returncode == 0 and result.stderr == "", result.stderr
    meta = json.loads(sidecar_path(tmp_path / "demos.csv").read_text())
    assert meta["import"]["warnings"] == []
