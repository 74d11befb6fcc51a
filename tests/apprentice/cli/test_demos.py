"""`apprentice demos generate|show` from the command line, reproducible. The commands run in this
process (`apprentice_here`): the command's own process, as a user starts it, is the end-to-end test's
(tests/apprentice/test_pipeline.py, whose `train all` generates demonstrations the same way)."""

from __future__ import annotations

import shutil

from tests.helpers import apprentice_here


def test_generate_and_show_from_the_command_line(tmp_path):
    out = tmp_path / "run" / "demos.csv"
    flags = ["--style", "aggressive", "--episodes", "6", "--bad", "3", "--seed", "3"]
    result = apprentice_here("demos", "generate", *flags, "--out", out)
    assert result.returncode == 0, result.stderr
    assert "pedal clipping rate" in result.stdout
    shown = apprentice_here("demos", "show", out, "--plot", tmp_path / "demos.png")
    assert shown.returncode == 0, shown.stderr
    assert "aggressive" in shown.stdout and (tmp_path / "demos.png").stat().st_size > 10_000
    again = apprentice_here("demos", "generate", *flags, "--out", tmp_path / "again.csv")
    assert again.returncode == 0
    assert (tmp_path / "again.csv").read_text() == out.read_text()
    shutil.rmtree(tmp_path / "run")
