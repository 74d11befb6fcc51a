"""The run config's `[scenario]`: one folder (as before, byte for byte), a list of folders, or a road
family built through the road cache; each wrong combination is one line naming the file."""

from __future__ import annotations

import json

import pytest

from apprentice.config import defaults, load_config, scenario_folders
from apprentice.pipeline import SHIPPED_CONFIG, Run
from sumo_net import DEFAULT_SCENARIO
from sumo_net.errors import InputError
from sumo_net.family import FamilySpec
from sumo_net.road_cache import layout_key


def test_the_default_scenario_section_is_as_before():
    assert defaults()["scenario"] == {"path": ""}
    config = load_config(SHIPPED_CONFIG)
    assert json.dumps(config["scenario"], sort_keys=True) == '{"path": ""}'
    assert scenario_folders(config["scenario"]) == [DEFAULT_SCENARIO.resolve()]


def _config(tmp_path, scenario: str):
    path = tmp_path / "run.toml"
    path.write_text(f"[scenario]\n{scenario}\n")
    return path


def test_paths_and_a_family_resolve_to_scenario_folders(tmp_path, small_family):
    paths = _config(tmp_path, f'paths = ["{DEFAULT_SCENARIO}", "{DEFAULT_SCENARIO}/road.sumocfg"]')
    listed = load_config(paths)["scenario"]
    assert scenario_folders(listed) == [DEFAULT_SCENARIO.resolve()] * 2
    family = _config(tmp_path, f'family = "{small_family}"\nn = 2\nseed = 7')
    section = load_config(family)["scenario"]
    cache = tmp_path / "cache"
    folders = scenario_folders(section, cache)
    layouts = [road.layout for road in FamilySpec.load(small_family).sample(2, 7)]
    assert folders == [cache / layout_key(layout) for layout in layouts]
    run = Run(tmp_path, {"run": {"workers": 0}, "scenario": listed})
    assert run.scenarios == [str(DEFAULT_SCENARIO.resolve())] * 2
    assert run.scenario == run.scenarios[0] and run.roads == tuple(run.scenarios)


@pytest.mark.parametrize(
    ("scenario", "expected"),
    [
        ('path = "a"\nfamily = "b.toml"\nn = 2', "not path and family"),
        ('family = "b.toml"', "n (the number of roads of the family): must be an integer in [1, 1000]"),
        ("n = 3", "n (and seed) go with family"),
        ('paths = "a"', "paths = 'a': expected a list"),
        ('paths = [""]', "not empty strings"),
        ('family = "b.toml"\nn = 2\nseed = -1', "seed: must be an integer in [0, 2147483647], got -1"),
        ('famly = "b.toml"', "unknown key(s) in [scenario]: 'famly'"),
    ],
)
def test_a_bad_scenario_section_is_one_line_naming_the_file(tmp_path, scenario, expected):
    path = _config(tmp_path, scenario)
    with pytest.raises(InputError) as error:
        load_config(path)
    assert str(error.value).startswith(str(path)) and expected in str(error.value)
