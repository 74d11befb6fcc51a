"""Numbers out of their range (issue 25): every number a person gives — in a config, a batch, a family,
a scenario's files, a sweep or a flag — is checked against its quantity's one range
(`sumo_net.ranges`) when it is read, and refused in one line naming the file (or flag) and the key,
before anything runs. They used to be accepted (1000 workers, 1e9 demonstrations, a 1e9 m road:
hangs and exhausted memory) or refused by a traceback after earlier stages had run.

The commands run in this process (`apprentice.cli.main.main`): each row is a refusal at read time, so
a subprocess per row would only add its start-up."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import pytest

from apprentice.cli.main import main
from sumo_net import DEFAULT_SCENARIO
from sumo_net.ranges import MAX_WORKERS_PER_CORE
from tests.helpers import SMALL_FAMILY
from tests.reliability.helpers import assert_bad_input, snapshot

TOO_MANY_WORKERS = MAX_WORKERS_PER_CORE * (os.cpu_count() or 1) + 1
LONG_NAME = "a" * 300


def cli(capsys, *args: object) -> subprocess.CompletedProcess:
    """`apprentice ARGS` in this process, as `tests.reliability.helpers.apprentice` returns it."""
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(args, code, out, err)


IRL_FILES = ["--demos", "OUT", "--out", "OUT"]
SAMPLE_OUT = ["--n", 2, "--out", "OUT"]

FLAGS = {  # the command's arguments (OUT, RUN, FAMILY: paths in the test's folder), the flag named
    "demos --workers 1000": (
        ["demos", "generate", "--episodes", 2, "--workers", 1000, "--out", "OUT"], "--workers"
    ),
    "demos --workers -1": (["demos", "generate", "--workers", -1, "--out", "OUT"], "--workers"),
    "demos --seed -1": (["demos", "generate", "--seed", -1, "--out", "OUT"], "--seed"),
    "demos --episodes 1e9": (["demos", "generate", "--episodes", 10**9, "--out", "OUT"], "--episodes"),
    "demos --speeds 25:1000": (["demos", "generate", "--speeds", "25:1000", "--out", "OUT"], "--speeds"),
    "evaluate --workers 1000": (["evaluate", "--run", "RUN", "--workers", 1000], "--workers"),
    "evaluate --workers -1": (["evaluate", "--run", "RUN", "--workers", -1], "--workers"),
    "report --workers 1000": (["report", "--run", "RUN", "--workers", 1000], "--workers"),
    "build --approach 1e9": (["scenario", "build", "OUT", "--approach", 1e9], "--approach"),
    "build --after 1e9": (["scenario", "build", "OUT", "--after", 1e9], "--after"),
    "build --limit 5000 km/h": (["scenario", "build", "OUT", "--limit", "0:5000"], "--limit"),
    "build --limit 0.001 km/h": (["scenario", "build", "OUT", "--limit", "0:0.001"], "--limit"),
    "build --cross-limit 1e9": (["scenario", "build", "OUT", "--cross-limit", 1e9], "--cross-limit"),
    "sample --n 1e6": (["scenario", "sample", "FAMILY", "--n", 10**6, "--out", "OUT"], "--n"),
    "sample --seed -1": (["scenario", "sample", "FAMILY", "--seed", -1, *SAMPLE_OUT], "--seed"),
    "irl fit --bootstrap 1e9": (["irl", "fit", *IRL_FILES, "--bootstrap", 10**9], "--bootstrap"),
    "irl fit --workers 1000": (["irl", "fit", *IRL_FILES, "--workers", 1000], "--workers"),
    "sweep --parallel 1000": (["sweep", "FAMILY", "--parallel", 1000], "--parallel"),
}  # fmt: skip


@pytest.mark.parametrize("name", FLAGS)
def test_out_of_range_flags_are_one_line_before_anything_runs(tmp_path, capsys, name):
    args, flag = FLAGS[name]
    (tmp_path / "RUN").mkdir()
    (tmp_path / "FAMILY").write_text(SMALL_FAMILY)
    before = snapshot(tmp_path)
    paths = {"OUT": tmp_path / "out", "RUN": tmp_path / "RUN", "FAMILY": tmp_path / "FAMILY"}
    result = cli(capsys, *(paths.get(a, a) for a in args))
    assert_bad_input(result, flag)
    assert snapshot(tmp_path) == before and not (tmp_path / "out").exists()


CONFIGS = {  # a config's text, the key its error must name
    "1e9 demonstrations": ("[demos]\nepisodes = 1000000000", "episodes"),
    "negative demos seed": ("[demos]\nseed = -1", "seed"),
    "a 1000 km/h start": ("[demos]\nspeeds_kmh = [25.0, 1000.0]", "speeds_kmh"),
    "gamma 1": ("[reinforce]\ngamma = 1.0", "gamma"),
    "gamma 0": ("[reinforce]\ngamma = 0", "gamma"),
    "gamma -1": ("[reinforce]\ngamma = -1.0", "gamma"),
    "sigma 0": ("[reinforce]\nsigma = 0.0", "sigma"),
    "sigma negative": ("[reinforce]\nsigma = -0.05", "sigma"),
    "no iterations": ("[reinforce]\nmax_iterations = 0", "max_iterations"),
    "no episodes per iteration": ("[reinforce]\nepisodes_per_iteration = 0", "episodes_per_iteration"),
    "learning rate 1e300": ("[reinforce]\nlearning_rate = 1e300", "learning_rate"),
    "negative learning rate": ("[reinforce]\nlearning_rate = -0.001", "learning_rate"),
    "negative return tolerance": ("[reinforce]\nreturn_tolerance = -1.0", "return_tolerance"),
    "negative step decay": ("[reinforce]\ndecay_iterations = -1", "decay_iterations"),
    "1e9 bootstrap resamples": ("[girl]\nbootstrap = 1000000000", "bootstrap"),
    "negative girl seed": ("[girl]\nseed = -1", "seed"),
    "no DDPG episodes": ("[ddpg]\nmax_episodes = 0", "max_episodes"),
    "DDPG memory 1e12": ("[ddpg]\nmemory_size = 1000000000000", "memory_size"),
    "DDPG policy delay 0": ("[ddpg]\npolicy_delay = 0", "policy_delay"),
    "negative DDPG target noise": ("[ddpg]\ntarget_noise = -0.2", "target_noise"),
    "DDPG target noise clip 0": ("[ddpg]\ntarget_noise_clip = 0.0", "target_noise_clip"),
    "DDPG twin critics 1": ("[ddpg]\ntwin_critics = 1", "twin_critics"),
    "an unknown DDPG keep rule": ('[ddpg]\nkeep = "best"', "keep"),
    "no DDPG candidates per road": ("[ddpg]\nkeep_per_road = 0", "keep_per_road"),
    "a negative DDPG keep margin": ("[ddpg]\nkeep_within = -1", "keep_within"),
    "DDPG rates decayed from 1.5": ("[ddpg]\nlr_decay_from = 1.5", "lr_decay_from"),
    "a DDPG actor average of β 1": (
        '[ddpg]\nkeep = "validation"\nactor_averages = [1.0]',
        "actor_averages",
    ),
    "1000 DDPG validation starts": ("[ddpg]\nvalidation_starts = 1000", "validation_starts"),
    "DDPG validation speeds reversed": ("[ddpg]\nvalidation_speeds = [25.0, 8.0]", "validation_speeds"),
    "a 1000 m/s DDPG validation start": (
        "[ddpg]\nvalidation_speeds = [8.0, 1000.0]",
        "validation_speeds",
    ),
    "DDPG validation with checks of every road": (
        '[ddpg]\nkeep = "validation"\ngreedy_roads = "every"',
        "keep",
    ),
    "unknown DDPG inputs": ('[ddpg]\ninputs = "rules"', "inputs"),
    "negative DDPG noise floor": ("[ddpg]\nnoise_floor = -0.01", "noise_floor"),
    "DDPG noise floor above σ₀": ("[ddpg]\nnoise_floor = 0.2", "noise_floor"),
    "a 300-character run name": (f'[run]\nname = "{LONG_NAME}"', "name"),
    "a million family roads": ('[scenario]\nfamily = "f.toml"\nn = 1000000', "n (the number of roads"),
    "a 1000 km/h summary start": ("[summary]\nspeeds_kmh = [1000.0]", "speeds_kmh"),
}


@pytest.mark.parametrize("name", CONFIGS)
def test_out_of_range_config_values_are_refused_before_any_stage(tmp_path, capsys, name):
    text, key = CONFIGS[name]
    config, run = tmp_path / "bad.toml", tmp_path / "run"
    config.write_text(text + "\n")
    line = assert_bad_input(cli(capsys, "train", "--config", config, "--run", run), str(config), key)
    assert f"[{text[1:].split(']')[0]}]" in line  # the section too
    assert not run.exists()  # no stage ran: the run folder was never made


CASE = "[[case]]\nspeed_kmh = 50\napproach_m = 200"
"""A good single case of a batch file, to which a row adds its bad key."""

GRID = "[[grid]]\nfamily = 'a'"
SPEEDS, APPROACHES = list(range(1, 101)), list(range(100, 300))
"""100 speeds × 200 approaches: 20 000 cases."""

BATCHES = {  # a batch file's text, the key its error must name
    "a 1e9 m approach": ("[[case]]\nspeed_kmh = 50\napproach_m = 1e9", "approach_m"),
    "a 1e9 m road after": (f"{CASE}\nafter_m = 1e9", "after_m"),
    "a 5000 km/h limit": (f"{CASE}\nlimits = [[0, 5000]]", "limits"),
    "a 1e9 km/h limit": (f"{CASE}\nlimits = [[0, 1e9]]", "limits"),
    "a 0.001 km/h limit": (f"{CASE}\nlimits = [[0, 0.001]]", "limits"),
    "a negative seed": (f"seed = -1\n{CASE}", "seed"),
    "a 300-character case id": (f"{CASE}\nid = '{LONG_NAME}'", "case id"),
    "20 000 cases": (f"{GRID}\nspeeds_kmh = {SPEEDS}\napproach_m = {APPROACHES}", "cases"),
}  # fmt: skip


@pytest.mark.parametrize("name", BATCHES)
def test_out_of_range_batch_values_are_refused_before_any_episode(tmp_path, capsys, name):
    text, key = BATCHES[name]
    batch, run = tmp_path / "bad.toml", tmp_path / "run"
    batch.write_text(text + "\n")
    run.mkdir()
    before = snapshot(tmp_path)
    assert_bad_input(cli(capsys, "evaluate", "--run", run, "--batch", batch), str(batch), key)
    assert snapshot(tmp_path) == before


FAMILIES = {  # (text in SMALL_FAMILY, its replacement), the key the error must name
    "a 1e9 m approach": (("approach_m = [120, 160]", "approach_m = [120, 1e9]"), "approach_m"),
    "a 1e9 m road after": (("after_m = 40", "after_m = 1e9"), "after_m"),
    "a 5000 km/h limit": (("limits_kmh = [50]", "limits_kmh = [5000]"), "limits_kmh[0]"),
    "a 0.001 km/h limit": (("limits_kmh = [50]", "limits_kmh = [0.001]"), "limits_kmh[0]"),
    "a 1e9 km/h choice": (("choices = [30, 40]", "choices = [30, 1e9]"), "limits_kmh[1]"),
    "a 1e9 km/h crossing": (("after_m = 40", "after_m = 40\ncross_limit_kmh = 1e9"), "cross_limit_kmh"),
}


@pytest.mark.parametrize("name", FAMILIES)
def test_out_of_range_family_values_are_refused_before_any_build(tmp_path, capsys, name):
    (old, new), key = FAMILIES[name]
    assert old in SMALL_FAMILY
    family, out, cache = tmp_path / "bad.toml", tmp_path / "out", tmp_path / "cache"
    family.write_text(SMALL_FAMILY.replace(old, new))
    args = ["scenario", "sample", family, "--n", 2, "--out", out, "--cache", cache]
    assert_bad_input(cli(capsys, *args), str(family), key)
    assert not out.exists() and not cache.exists()


APPROACH_LANE = r'(<lane id="start_to_stop_0" index="0" speed=")16\.6667(" length=")400\.0000"'
"""The default road's approach lane in its net: speed 60 km/h (m/s), length 400 m."""

SCENARIO_EDITS = {  # file, (regex, replacement), what the error must say
    "a 5000 km/h lane": ("road.net.xml", (APPROACH_LANE, r'\g<1>1388.8889\g<2>400.0000"'), "5000 km/h"),
    "a 0.001 km/h lane": ("road.net.xml", (APPROACH_LANE, r'\g<1>0.0003\g<2>400.0000"'), "0.001 km/h"),
    "a 1e9 m lane": ("road.net.xml", (APPROACH_LANE, r'\g<1>16.6667\g<2>1e9"'), "length='1e9'"),
    "a 1e9 s time limit": ("road.sumocfg", ('<end value="230"', '<end value="1e9"'), "<time> end"),
}  # fmt: skip


@pytest.mark.parametrize("name", SCENARIO_EDITS)
def test_out_of_range_scenario_files_are_one_line(tmp_path, capsys, name):
    file, (pattern, replacement), problem = SCENARIO_EDITS[name]
    folder = tmp_path / "road"
    shutil.copytree(DEFAULT_SCENARIO, folder)
    text = (folder / file).read_text()
    edited = re.sub(pattern, replacement, text)
    assert edited != text
    (folder / file).write_text(edited)
    before = snapshot(tmp_path)
    assert_bad_input(cli(capsys, "scenario", "check", folder), file, problem)
    assert snapshot(tmp_path) == before


SWEEPS = {  # a sweep file's text, what its error must name
    "a missing batch": (
        '[sweep]\nbatch = "nobatch.toml"\n[grid]\n"demos.seed" = [0, 1]', "nobatch.toml: no such"
    ),
    "1e10 trials": (
        "[grid]\n" + "\n".join(f'"demos.{k}" = {list(range(1, 11))}' for k in ("seed", "episodes"))
        + "\n" + "\n".join(f'"{s}.seed" = {list(range(10))}' for s in ("girl", "reinforce", "ddpg")),
        "trials",
    ),
    "1000 trials at once": ("[sweep]\nparallel = 1000\n[grid]\n\"demos.seed\" = [0, 1]", "parallel"),
}  # fmt: skip


@pytest.mark.parametrize("name", SWEEPS)
def test_out_of_range_sweeps_are_refused_before_any_trial(tmp_path, capsys, name):
    text, problem = SWEEPS[name]
    sweep, out = tmp_path / "sweep.toml", tmp_path / "out"
    sweep.write_text(text + "\n")
    assert_bad_input(cli(capsys, "sweep", sweep, "--out", out), str(tmp_path), problem)
    assert not out.exists()


def test_the_ends_of_each_range_are_accepted():
    """The ranges are inclusive where they say so: a 10 km road, limits of 5 and 200 km/h, γ just
    below 1, the most workers, one episode."""
    from agent.ddpg import DDPGConfig
    from agent.reinforce import ReinforceConfig
    from apprentice.config import DemosSection, RunSection
    from sumo_net.build import RoadLayout, parse_limits

    RoadLayout(approach=10_000.0, after=10_000.0, limits=parse_limits(["0:5", "100:200"]))
    RoadLayout(cross_limit=200 / 3.6)
    RunSection(workers=TOO_MANY_WORKERS - 1)
    DemosSection(episodes=1, bad=0, speeds_kmh=(1.0, 150.0), seed=2**31 - 1)
    ReinforceConfig(gamma=0.9999, max_iterations=1, episodes_per_iteration=1, return_tolerance=0.0)
    DDPGConfig(max_episodes=1, patience=0, noise_std=0.0)
