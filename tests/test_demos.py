"""Demonstrations from SUMO's driver model: styles, bad kinds, the CSV format and its validation."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from irl.demos.dataset import DemoSet, EpisodeInfo, append, demo_meta
from irl.demos.summary import episode_metrics
from irl.demos.sumo_drivers import generate, plan_episodes
from sumo_net import DEFAULT_SCENARIO, RolloutPool, Scenario
from sumo_net.dynamics import G
from tests.conftest import run_apprentice

STYLES = ("normal", "aggressive", "conservative")


def make_set(pool: RolloutPool, style: str, episodes: int, bad: int, seed: int = 0) -> DemoSet:
    plan = plan_episodes(str(DEFAULT_SCENARIO), style, episodes, bad, (25.0, 70.0), seed)
    trajectories = generate(plan, pool, progress=None)
    infos = [
        EpisodeInfo("sumo", e.style, "bad" if e.bad_kind else "good", e.bad_kind, e.case.seed)
        for e in plan
    ]
    meta = demo_meta(Scenario.load(DEFAULT_SCENARIO), pool.step_length, ["test"])
    return DemoSet.from_trajectories(trajectories, infos, meta)


@pytest.fixture(scope="module")
def sets() -> dict[str, DemoSet]:
    with RolloutPool(workers=2) as pool:
        return {style: make_set(pool, style, episodes=18, bad=6, seed=1) for style in STYLES}


@pytest.fixture(scope="module")
def metrics(sets) -> dict[str, pd.DataFrame]:
    return {style: episode_metrics(demos) for style, demos in sets.items()}


def good(table: pd.DataFrame) -> pd.DataFrame:
    return table[table["label"] == "good"]


def test_styles_differ_as_named(metrics):
    braking = {s: good(m)["peak_braking"].mean() for s, m in metrics.items()}
    assert braking["aggressive"] > braking["normal"] > braking["conservative"]
    speed = {s: good(m)["mean_speed"].mean() for s, m in metrics.items()}
    assert speed["conservative"] < speed["normal"]


@pytest.mark.parametrize("style", ["normal", "conservative"])
def test_good_normal_and_conservative_episodes_are_successes(metrics, style):
    table = good(metrics[style])
    assert len(table) == 12 and table["success"].all(), table[~table["success"]]


def test_good_aggressive_episodes_stop_in_the_window(metrics):
    table = good(metrics["aggressive"])
    assert (table["outcome"] == "stopped").all()
    assert table["stop_distance"].between(0.0, 5.0).all()


def test_bad_kinds_do_what_they_say(metrics):
    table = pd.concat(metrics.values())
    bad = table[table["label"] == "bad"]
    assert set(bad["bad_kind"]) == {"speeding", "late_braking", "short_stop"}
    assert (table.loc[table["label"] == "good", "bad_kind"] == "").all()
    speeding = bad[bad["bad_kind"] == "speeding"]
    assert speeding["peak_overspeed"].between(0.10, 0.20).all()
    late = bad[bad["bad_kind"] == "late_braking"]
    assert (late["peak_braking"] > 0.5 * G).all() and (late["outcome"] == "stopped").all()
    short = bad[bad["bad_kind"] == "short_stop"]
    assert short["stop_distance"].between(20.0, 60.0).all() and (short["outcome"] == "stopped").all()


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
    result = run_apprentice("demos", "show", path)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert path in result.stderr and message in result.stderr


def test_generate_and_show_from_the_command_line(tmp_path):
    out = tmp_path / "run" / "demos.csv"
    flags = ["--style", "aggressive", "--episodes", "6", "--bad", "3", "--seed", "3"]
    result = run_apprentice("demos", "generate", *flags, "--out", out)
    assert result.returncode == 0, result.stderr
    assert "pedal clipping rate" in result.stdout
    shown = run_apprentice("demos", "show", out, "--plot", tmp_path / "demos.png")
    assert shown.returncode == 0, shown.stderr
    assert "aggressive" in shown.stdout and (tmp_path / "demos.png").stat().st_size > 10_000
    again = run_apprentice("demos", "generate", *flags, "--out", tmp_path / "again.csv")
    assert again.returncode == 0
    assert (tmp_path / "again.csv").read_text() == out.read_text()
    shutil.rmtree(tmp_path / "run")
