"""Reliability: a bad config is refused before anything is written, concurrent writers never lose
data, and a set whose writer was killed between its two files still loads."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
import time

import pytest

from apprentice.cli.main import main as apprentice
from irl.demos.dataset import DemoSet, append, sidecar_path
from irl.demos.generate import DemoSpec, generate_demos
from sumo_net.errors import InputError
from sumo_net.files import locked
from tests.helpers import ROOT
from tests.reliability.helpers import snapshot

BAD_CONFIGS = {
    "text_for_an_integer": ("demos", 'episodes = "many"'),
    "quoted_integer": ("demos", 'episodes = "150"'),
    "fraction_for_an_integer": ("demos", "episodes = 10.7"),
    "negative_workers": ("run", "workers = -1"),
    "a_thousand_workers": ("run", "workers = 1000"),
    "unknown_choice": ("expert", 'fit_on = "best"'),
    "speeds_backwards": ("demos", "speeds_kmh = [70, 25]"),
    "text_for_a_number": ("reinforce", 'gamma = "high"'),
    "not_a_number": ("reinforce", "gamma = nan"),
    "negative_bootstrap": ("girl", "bootstrap = -3"),
    "run_name_leaves_runs": ("run", 'name = "../escaped"'),
    "unknown_key": ("girl", "unknown = 1"),
    "key_the_pipeline_sets": ("reinforce", "workers = 1"),
    "ddpg_gamma_out_of_range": ("ddpg", "gamma = 1.5"),
}


@pytest.mark.parametrize("case", sorted(BAD_CONFIGS))
def test_bad_config_values_are_refused_before_anything_is_written(case, tmp_path, capsys):
    section, line = BAD_CONFIGS[case]
    config = tmp_path / "bad.toml"
    config.write_text(f"[{section}]\n{line}\n")
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text("# the earlier run's config\n")
    before = snapshot(tmp_path)
    code = apprentice(["train", "all", "--config", str(config), "--run", str(run)])
    stderr = capsys.readouterr().err
    assert code == 2, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr
    assert str(config) in lines[0] and f"[{section}]" in lines[0]
    assert snapshot(tmp_path) == before


@pytest.fixture(scope="module")
def small_set(tmp_path_factory) -> DemoSet:
    out = tmp_path_factory.mktemp("demos") / "demos.csv"
    return generate_demos(DemoSpec(episodes=3, bad=0), 0, out, ["test"]).demos


def _append_many(paths: list[str], demos: DemoSet, times: int, together) -> None:
    """Append `demos` `times` times to each of `paths` in turn, each file started at once with the
    other writer (`together`: a barrier of the two)."""
    for path in paths:
        together.wait(timeout=120)  # a writer gone: the other fails rather than waits
        for _ in range(times):
            append(path, demos)


@pytest.mark.parametrize(
    "trials", [3, pytest.param(20, marks=pytest.mark.slow)], ids=["3 trials", "20 trials"]
)
def test_concurrent_appends_keep_every_episode(small_set, tmp_path, trials):
    """Two writer processes append to the same set, a new set each trial (the same two processes:
    each start costs seconds of imports)."""
    context = multiprocessing.get_context("spawn")
    paths = [tmp_path / f"set{trial}.csv" for trial in range(trials)]
    together = context.Barrier(2)
    args = (list(map(str, paths)), small_set, 3, together)
    writers = [context.Process(target=_append_many, args=args) for _ in range(2)]
    for writer in writers:
        writer.start()
    for writer in writers:
        writer.join(timeout=120 * trials)
        assert writer.exitcode == 0
    for path in paths:
        loaded = DemoSet.load(path)
        assert loaded.n_episodes == 2 * 3 * small_set.n_episodes
        assert len(json.loads(sidecar_path(path).read_text())["commands"]) == 6


def test_a_second_run_on_one_folder_is_refused_in_one_line(tmp_path):
    with locked(tmp_path, wait=False, what="run folder"):
        code = (
            "import sys; from sumo_net.files import locked; from sumo_net.errors import InputError\n"
            "try:\n    with locked(sys.argv[1], wait=False, what='run folder'): pass\n"
            "except InputError as e:\n    print(e); sys.exit(2)\n"
        )
        result = subprocess.run(
            [sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=False
        )
        assert result.returncode == 2 and f"pid {os.getpid()}" in result.stdout
    with locked(tmp_path, wait=False, what="run folder"):
        pass  # released: the next one gets it


def test_a_set_killed_between_its_data_and_its_sidecar_keeps_every_row(small_set, tmp_path, capsys):
    path = tmp_path / "demos.csv"
    small_set.save(path)
    sidecar = sidecar_path(path).read_text()
    append(path, small_set)
    sidecar_path(path).write_text(sidecar)  # as if killed after the CSV's rename, before the sidecar's
    loaded = DemoSet.load(path)
    assert loaded.n_episodes == 2 * small_set.n_episodes
    assert "an append was interrupted" in capsys.readouterr().err
    json.loads(sidecar)  # the previous sidecar is whole


def test_a_sidecar_that_lists_more_rows_than_its_csv_is_refused(small_set, tmp_path):
    path = tmp_path / "demos.csv"
    small_set.save(path)
    meta = json.loads(sidecar_path(path).read_text())
    sidecar_path(path).write_text(json.dumps({**meta, "rows": meta["rows"] + 1}))
    with pytest.raises(InputError, match="sidecar lists"):
        DemoSet.load(path)


@pytest.mark.slow
def test_kill_9_during_an_append_loses_nothing_that_was_saved(small_set, tmp_path):
    path = tmp_path / "demos.csv"
    small_set.save(path)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    args = ["demos", "generate", "--episodes", "6", "--bad", "0", "--workers", "0"]
    for delay in (0.5, 1.5, 2.5, 3.5, 5.0):
        command = [sys.executable, "-m", "apprentice.cli", *args, "--append", "--out", str(path)]
        writer = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        writer.kill()
        writer.wait()
        loaded = DemoSet.load(path)
        assert loaded.n_episodes >= small_set.n_episodes
        assert loaded.n_episodes % 3 == 0  # whole appends only: 3 + 6k
    append(path, small_set)  # the next writer clears what the killed ones left
    assert not [p.name for p in tmp_path.iterdir() if p.name.endswith(".partial")]
