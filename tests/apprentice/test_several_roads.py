"""`[scenario]` naming several roads: every stage of `apprentice train all` draws its episodes over them
(the demonstrations' road column and sidecar, the stop check, GIRL's rollouts, REINFORCE, DDPG, the
summary), `apprentice evaluate` takes them as the seen roads, and bad `[scenario]` input is one line."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from apprentice.evaluation.batch import DEFAULT_BATCH, load_batch, seen_on_roads
from irl.demos.dataset import DemoError, DemoSet, append, check_recorded_scenario, sidecar_path
from irl.demos.generate import DemoSpec, generate_demos
from irl.girl_inputs import rollout_cases
from sumo_net import DEFAULT_SCENARIO, Scenario
from tests.helpers import apprentice_here, run_apprentice

SMALL_RUN = """
[run]
name = "roads"
workers = 2
[scenario]
family = "{family}"
n = 3
seed = 1
[demos]
episodes = 12
bad = 3
[girl]
source = "rollouts"
bootstrap = 5
[reinforce]
episodes_per_iteration = 6
max_iterations = 2
[ddpg]
max_episodes = 3
memory_size = 400
learning_starts = 200
checkpoint_every = 1
[summary]
speeds_kmh = [50.0]
"""


@pytest.fixture(scope="module")
def two_road_set(limit_drop_scenario, tmp_path_factory):
    """Six demonstrations over the shipped road and the limit-drop road."""
    out = tmp_path_factory.mktemp("roads") / "demos.csv"
    roads = (DEFAULT_SCENARIO, limit_drop_scenario.folder)
    spec = DemoSpec(episodes=6, bad=0, seed=3, speeds_kmh=(30.0, 50.0), scenario=roads)
    generate_demos(spec, workers=0, out=out, command=["test"])
    return out, [Scenario.load(road) for road in roads]


def test_each_demonstration_records_its_road(two_road_set):
    out, roads = two_road_set
    demos = DemoSet.load(out)
    table = demos.episode_table()
    assert sorted(table["road"].value_counts().tolist()) == [3, 3]  # an equal share each
    listed = json.loads(sidecar_path(out).read_text())["roads"]
    assert [(r["scenario"], r["scenario_hash"]) for r in listed] == [
        (str(road.folder), road.files_hash()) for road in roads
    ]
    assert check_recorded_scenario(out, demos.meta) == [str(road.folder) for road in roads]
    for episode, road in table[["episode", "road"]].itertuples(index=False):  # its own road's limit
        limit = demos.rows.loc[demos.rows["episode"] == episode, "v_lim"].iloc[-1]
        assert limit == pytest.approx(roads[road].limits[-1].speed, abs=1e-3)
    cases = rollout_cases(demos, episodes=10)
    assert {case.scenario for case in cases} == {road["scenario"] for road in listed}


def test_appends_keep_one_list_of_roads(two_road_set, tmp_path):
    out, _ = two_road_set
    demos = DemoSet.load(out)
    assert append(tmp_path / "same.csv", demos).n_episodes == 6
    assert append(tmp_path / "same.csv", demos).n_episodes == 12
    meta = {k: v for k, v in demos.meta.items() if k != "roads"} | demos.meta["roads"][0]
    one_road = DemoSet(demos.rows[demos.rows["road"] == 0], meta)
    with pytest.raises(DemoError, match="the roads differ"):
        append(tmp_path / "same.csv", one_road)


def test_an_older_set_without_the_road_column_reads_as_road_0(two_road_set, tmp_path):
    out, _ = two_road_set
    demos = DemoSet.load(out)
    old = tmp_path / "old.csv"
    rows = demos.rows[demos.rows["road"] == 0].drop(columns="road")
    rows.to_csv(old, index=False)
    meta = {k: v for k, v in demos.meta.items() if k not in ("roads", "rows", "episodes")}
    sidecar_path(old).write_text(json.dumps(meta | demos.meta["roads"][0]))
    loaded = DemoSet.load(old)
    assert (loaded.rows["road"] == 0).all() and loaded.n_episodes == 3
    assert check_recorded_scenario(old, loaded.meta) == [str(DEFAULT_SCENARIO.resolve())]


def test_a_road_index_beyond_the_sidecar_is_one_line(two_road_set, tmp_path):
    out, _ = two_road_set
    bad = tmp_path / "bad.csv"
    pd.read_csv(out).assign(road=2).to_csv(bad, index=False)
    sidecar_path(bad).write_text(sidecar_path(out).read_text())
    with pytest.raises(DemoError, match="column road: not one of the sidecar's 2 road"):
        DemoSet.load(bad)


def test_the_runs_roads_are_the_seen_family_of_an_evaluation(limit_drop_scenario):
    batch = load_batch(DEFAULT_BATCH)
    seen_speeds = {c.initial_speed for c in batch.cases if c.family == "seen"}
    roads = [str(DEFAULT_SCENARIO), str(limit_drop_scenario.folder)]  # starts ≤ 70 km/h stay fair
    widened = seen_on_roads(batch, roads)
    seen = [c for c in widened.cases if c.family == "seen"]
    assert {c.scenario for c in seen} == set(roads) and len(seen) == 2 * len(seen_speeds)
    assert {c.initial_speed for c in seen} == seen_speeds
    assert len(widened.cases) == len(seen) + len(batch.cases)
    assert {c.family for c in widened.cases[len(seen) :]} == {"unseen"}
    assert len({c.seed for c in seen}) == len(seen)


@pytest.fixture(scope="module")
def small_run(small_family, tmp_path_factory):
    folder = tmp_path_factory.mktemp("several")
    config = folder / "roads.toml"
    config.write_text(SMALL_RUN.format(family=small_family))
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("XDG_CACHE_HOME", str(folder / "cache"))
        result = run_apprentice("train", "all", "--config", config, "--run", folder / "run")
    return folder / "run", result


@pytest.mark.slow
def test_every_stage_drives_more_than_one_road(small_run):
    run, result = small_run
    assert result.returncode == 0, result.stderr[-3000:]
    demos = DemoSet.load(run / "demos.csv")
    assert len(demos.meta["roads"]) == 3 and demos.rows["road"].nunique() == 3
    assert pd.read_csv(run / "expert_check.csv")["road"].nunique() == 3
    assert "stop check successes per road" in result.stdout
    assert len({case.scenario for case in rollout_cases(demos)}) == 3  # GIRL's rollouts
    assert (pd.read_csv(run / "reinforce/reinforce_log.csv")["roads"] == 3).all()
    ddpg = pd.read_csv(run / "ddpg/ddpg_log.csv")
    assert ddpg["greedy_road"].tolist() == [0, 1, 2]
    assert ddpg["road"].between(0, 2).all()
    assert pd.read_csv(run / "summary.csv")["road"].nunique() == 3


@pytest.mark.parametrize(
    ("scenario", "expected"),
    [
        ('paths = ["no/such/road"]', "no/such/road"),
        ('family = "{bad_family}"\nn = 2', "malformed TOML"),
    ],
)
def test_a_missing_road_or_a_malformed_family_is_one_line_and_exit_2(scenario, expected, tmp_path):
    bad_family = tmp_path / "bad.toml"
    bad_family.write_text("approach_m = [120,")
    config = tmp_path / "run.toml"
    config.write_text("[scenario]\n" + scenario.format(bad_family=bad_family) + "\n")
    result = apprentice_here("train", "all", "--config", config, "--run", tmp_path / "run")
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1 and expected in result.stderr, result.stderr
    assert not (tmp_path / "run").exists()
