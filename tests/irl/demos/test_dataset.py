"""The demonstration set on disk: exact round trips, crash-safe saves, appends, and broken files
refused in one line."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from irl.demos.dataset import DemoSet, append
from sumo_net import DEFAULT_SCENARIO, Scenario
from tests.helpers import apprentice_here


def test_save_load_round_trip_is_exact(sets, tmp_path):
    demos = sets["normal"]
    demos.save(tmp_path / "demos.csv")
    back = DemoSet.load(tmp_path / "demos.csv")
    pd.testing.assert_frame_equal(back.rows, demos.rows)
    assert back.meta["step_length"] == demos.meta["step_length"]
    assert back.meta["scenario_hash"] == Scenario.load(DEFAULT_SCENARIO).files_hash()


def test_a_crash_during_save_leaves_the_old_file(sets, tmp_path, monkeypatch):
    path = tmp_path / "demos.csv"
    sets["normal"].save(path)
    before = path.read_bytes()

    def crash(self, f, **kwargs):
        f.write("episode,step\n0,0\n")
        raise KeyboardInterrupt

    monkeypatch.setattr(pd.DataFrame, "to_csv", crash)
    with pytest.raises(KeyboardInterrupt):
        sets["aggressive"].save(path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos.csv", "demos.json"]


def test_append_keeps_every_earlier_episode(sets, tmp_path):
    path = tmp_path / "demos.csv"
    append(path, sets["normal"])
    combined = append(path, sets["conservative"])
    assert combined.n_episodes == sets["normal"].n_episodes + sets["conservative"].n_episodes
    loaded = DemoSet.load(path)
    first = loaded.rows[loaded.rows["episode"] < sets["normal"].n_episodes].reset_index(drop=True)
    pd.testing.assert_frame_equal(first, sets["normal"].rows)
    assert list(loaded.episode_table()["style"].unique()) == ["normal", "conservative"]


def _broken(tmp_path, sets, edit) -> str:
    path = tmp_path / "demos.csv"
    sets["normal"].save(path)
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    edit(table)
    table.to_csv(path, index=False)
    return str(path)


BROKEN = {
    "missing column": (lambda t: t.pop("d_stop"), "missing column(s) d_stop"),
    "NaN": (lambda t: t.loc.__setitem__((5, "v"), "nan"), "line 7, column v"),
    "infinity": (lambda t: t.loc.__setitem__((2, "d_stop"), "inf"), "line 4, column d_stop"),
    "text for a number": (lambda t: t.loc.__setitem__((6, "v"), "fast"), "line 8, column v"),
    "text for an integer": (lambda t: t.loc.__setitem__((6, "step"), "x"), "line 8, column step"),
    "steps out of order": (lambda t: t.loc.__setitem__((3, "step"), "9"), "line 5, column step"),
    "pedal out of range": (lambda t: t.loc.__setitem__((4, "pedal"), "1.5"), "line 6, column pedal"),
    "mixed step lengths": (
        lambda t: t.__setitem__(
            "t", (t["t"].astype(float) * np.where(t.index > 10, 2.0, 1.0)).astype(str)
        ),
        "column t: mixed step lengths",
    ),
    "unknown label": (lambda t: t.loc.__setitem__((2, "label"), "meh"), "line 4, column label"),
}


@pytest.mark.parametrize("kind", sorted(BROKEN))
def test_broken_files_give_one_line_and_exit_2(sets, tmp_path, kind):
    edit, message = BROKEN[kind]
    path = _broken(tmp_path, sets, edit)
    result = apprentice_here("demos", "show", path)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert path in result.stderr and message in result.stderr
