"""Reliability: a command deletes or replaces only what it made, marked as such. A cache, a run's
road cache, an evaluation, a report, a sweep and a family folder: a user's files there (hidden ones
included, and the targets of symbolic links) are never deleted or overwritten, and grid values that
would share one trial folder are refused before anything runs. The commands run in this process
(`tests.helpers.apprentice_here`): what they write or refuse is tested here, not their processes."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from apprentice.sweep.grid import load_sweep
from sumo_net import DEFAULT_SCENARIO
from sumo_net.errors import InputError
from sumo_net.family import FamilySpec
from sumo_net.road_cache import cached_roads
from tests.apprentice.test_sweep import sweep_file
from tests.helpers import apprentice_here as apprentice
from tests.reliability.conftest import copy_run
from tests.reliability.helpers import assert_bad_input, snapshot


def users_folder(folder: Path) -> Path:
    """A folder of a user's own files: hidden ones, a subfolder, and names a command also writes."""
    (folder / ".git").mkdir(parents=True)
    (folder / ".git" / "HEAD").write_text("ref: refs/heads/main\n")
    (folder / ".env").write_text("TOKEN=mine\n")
    return folder


def test_a_cache_folder_keeps_its_hidden_entries(small_family, tmp_path):
    cache = users_folder(tmp_path / "repository")
    before = snapshot(cache)
    result = apprentice(
        "scenario", "sample", small_family, "--n", "1", "--out", tmp_path / "o", "--cache", cache
    )
    assert result.returncode == 0, result.stderr
    assert {k: v for k, v in snapshot(cache).items() if k in before} == before


def test_a_run_whose_road_cache_links_elsewhere_keeps_what_is_there(run, batch, tmp_path):
    home = users_folder(tmp_path / "home")
    (home / ".ssh").mkdir()
    (home / ".ssh" / "id_ed25519").write_text("private\n")
    (home / ".bashrc").write_text("alias ll='ls -l'\n")
    before = snapshot(home)
    copy = copy_run(run, tmp_path / "run")
    (copy / "scenarios").symlink_to(home)
    args = ["--policies", "sumo", "--batch", batch, "--full", "--workers", 0]
    result = apprentice("evaluate", "--run", copy, *args)
    assert result.returncode == 0, result.stderr
    assert {k: v for k, v in snapshot(home).items() if k in before} == before


def test_evaluate_refuses_an_out_folder_of_a_users_files(run, batch, tmp_path):
    out = tmp_path / "mine"
    (out / "trajectories").mkdir(parents=True)
    (out / "summary.csv").write_text("my,summary\n")
    (out / "metrics.csv").write_text("my,metrics\n")
    (out / "trajectories" / "sumo.npz").write_bytes(b"mine")
    before = snapshot(out)
    result = apprentice("evaluate", "--run", run, "--policies", "sumo", "--batch", batch, "--out", out)
    assert_bad_input(result, str(out), "not made by apprentice evaluate")
    assert snapshot(out) == before


def test_report_refuses_an_out_folder_holding_a_users_report(evaluated_run, tmp_path):
    out = tmp_path / "notes"
    out.mkdir()
    (out / "report.md").write_text("# my own report\n")
    result = apprentice("report", "--run", evaluated_run, "--out", out)
    assert_bad_input(result, str(out), "not made by apprentice report")
    assert snapshot(out) == {"report.md": b"# my own report\n"}


def test_a_report_names_its_files_relative_to_the_run(evaluated_run, tmp_path):
    out = tmp_path / "report"
    result = apprentice("report", "--run", evaluated_run.resolve(), "--out", out)
    assert result.returncode == 0, result.stderr
    for name in ("report.html", "report.md"):
        text = (out / name).read_text()
        assert str(tmp_path.parent) not in text and str(evaluated_run.resolve()) not in text
        assert "apprentice replay --run . --policy sumo" in text and "--batch ../../batch" in text


def test_a_report_folder_that_is_a_link_is_refused_and_its_target_kept(evaluated_run, tmp_path):
    target = tmp_path / "elsewhere"
    target.mkdir()
    link = tmp_path / "report"
    link.symlink_to(target)
    result = apprentice("report", "--run", evaluated_run, "--out", link)
    assert_bad_input(result, str(link), "symbolic link")
    assert link.is_symlink() and list(target.iterdir()) == []


def test_sweep_refuses_an_out_folder_that_is_a_run(evaluated_run, tmp_path):
    path = sweep_file(tmp_path, '"*.seed" = [0]\n')
    run = shutil.copytree(evaluated_run, tmp_path / "run", symlinks=True)
    (run / "report").mkdir(exist_ok=True)
    (run / "report" / "report.md").write_text("the run's report\n")
    before = snapshot(run)
    result = apprentice("sweep", path, "--out", run, cwd=tmp_path)
    assert_bad_input(result, str(run), "not made by apprentice sweep")
    assert snapshot(run) == before


@pytest.mark.parametrize(
    "grid",
    [
        pytest.param('"*.seed" = [1, 1]\n', marks=pytest.mark.slow),
        '"scenario.path" = ["roads/x-y", "roads/x/y"]\n',
    ],
    ids=["a value twice", "values with one folder name"],
)
def test_grid_values_that_share_a_trial_folder_are_refused_before_anything_runs(grid, tmp_path):
    for road in ("roads/x-y", "roads/x/y"):
        shutil.copytree(DEFAULT_SCENARIO, tmp_path / road)
    path = sweep_file(tmp_path, grid)
    with pytest.raises(InputError, match="both make the trial folder"):
        load_sweep(path)
    result = apprentice("sweep", path, "--out", tmp_path / "out", cwd=tmp_path)
    assert_bad_input(result, str(path), "both make the trial folder")
    assert not (tmp_path / "out").exists()


def test_a_cache_entry_holding_another_road_is_refused(small_family, tmp_path):
    cache = tmp_path / "cache"
    roads = FamilySpec.load(small_family).sample(6, seed=0)
    first, second = (road.layout for road in roads[:2])
    one, other = cached_roads(cache, [first, second])
    shutil.rmtree(one)
    shutil.copytree(other, one)  # a valid road, but not the one of its key
    before = snapshot(cache)
    with pytest.raises(InputError, match="holds another road than its key's"):
        cached_roads(cache, [first])
    result = apprentice(
        "scenario", "sample", small_family, "--n", "6", "--out", tmp_path / "o", "--cache", cache
    )
    assert_bad_input(result, str(one / "layout.json"), one.name)
    assert snapshot(cache) == before
