"""Batch evaluation, the report and replays: columns, reproducibility, failures, bad input."""

import json
import os
import shutil
import signal
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from apprentice.cli.main import main
from apprentice.evaluation.batch import DEFAULT_BATCH, load_batch
from apprentice.evaluation.results import (
    METRIC_COLUMNS,
    load_metrics,
    load_trajectories,
    trajectory_metrics,
)
from sumo_net import DEFAULT_SCENARIO, Trajectory
from sumo_net.dynamics import G
from sumo_net.ranges import KMH


@pytest.fixture(scope="module")
def evaluated(run, batch, tmp_path_factory):
    """`sumo` and `expert` on the tiny batch, with 1 and with 2 workers, and again in this process
    (workers 0): the output folders."""
    outs = {}
    for name, workers in (("one", 1), ("two", 2), ("again", 0)):
        out = tmp_path_factory.mktemp(f"evaluation-{name}")
        args = ["evaluate", "--run", run, "--policies", "sumo,expert", "--batch", batch]
        assert main([*map(str, args), "--out", str(out), "--workers", str(workers)]) == 0
        outs[name] = out
    return outs


def test_metrics_have_the_expected_columns(evaluated):
    metrics = load_metrics(evaluated["two"] / "metrics.csv")
    returns = ("return_stop", "return_speed", "return_comfort")  # the run's terms, after `return`
    at = METRIC_COLUMNS.index("return") + 1
    assert tuple(metrics.columns) == (*METRIC_COLUMNS[:at], *returns, *METRIC_COLUMNS[at:])
    assert list(metrics["policy"]) == ["sumo", "sumo", "expert", "expert"]
    assert list(metrics["case_id"]) == ["unseen-a150-v50", "road-60"] * 2  # grids, then cases
    assert (metrics["error"] == "").all()
    assert metrics["approach_m"].to_numpy() == pytest.approx([150, 400, 150, 400], abs=0.05)
    assert metrics[metrics["policy"] == "sumo"]["success"].all()  # the reference drives both roads
    assert np.isfinite(metrics[["return", "return_stop", "return_speed", "return_comfort"]]).all().all()
    summary = (evaluated["two"] / "summary.csv").read_text()
    assert "seen" in summary and "unseen" in summary and "success_rate" in summary
    states = load_trajectories(evaluated["two"] / "trajectories" / "expert.npz")
    assert set(states) == {"road-60", "unseen-a150-v50"} and states["road-60"].shape[1] == 7


def test_metrics_parquet_holds_the_csv_table(evaluated):
    pytest.importorskip("pyarrow")
    import pandas as pd

    csv = load_metrics(evaluated["two"] / "metrics.csv")
    parquet = pd.read_parquet(evaluated["two"] / "metrics.parquet")
    assert list(parquet.columns) == list(csv.columns) and len(parquet) == len(csv) > 0
    assert np.allclose(parquet["stop_distance_m"], csv["stop_distance_m"], equal_nan=True)


def test_same_numbers_twice_and_with_one_or_two_workers(evaluated):
    for name in ("metrics.csv", "style_cases.csv", "summary.csv"):
        one, two, again = ((evaluated[k] / name).read_text() for k in ("one", "two", "again"))
        assert one == two == again, name
    one = load_trajectories(evaluated["one"] / "trajectories" / "expert.npz")
    two = load_trajectories(evaluated["two"] / "trajectories" / "expert.npz")
    for case_id, states in one.items():
        np.testing.assert_array_equal(states, two[case_id])


def test_a_broken_scenario_is_recorded_and_the_other_case_runs(run, tmp_path):
    broken = tmp_path / "broken"
    shutil.copytree(DEFAULT_SCENARIO, broken)
    (broken / "road.net.xml").write_text("<net><edge id='x'>")
    batch = tmp_path / "broken.toml"
    batch.write_text(
        f'[[case]]\nid = "broken"\nspeed_kmh = 50\nscenario = "{broken}"\n'
        f'[[case]]\nid = "fine"\nspeed_kmh = 50\nscenario = "{DEFAULT_SCENARIO}"\n'
    )
    out = tmp_path / "evaluation"
    args = ["evaluate", "--run", run, "--policies", "expert", "--batch", batch, "--out", out]
    assert main([*map(str, args), "--workers", "0"]) == 0
    metrics = load_metrics(out / "metrics.csv").set_index("case_id")
    assert "malformed XML" in metrics.loc["broken", "error"]
    assert metrics.loc["broken", "outcome"] == "error" and not metrics.loc["broken", "success"]
    assert metrics.loc["fine", "error"] == "" and metrics.loc["fine", "outcome"] == "stopped"


def test_report_is_self_contained_and_says_what_is_absent(run, evaluated, tmp_path):
    out = tmp_path / "report"
    args = ["report", "--run", run, "--evaluation", evaluated["two"], "--out", out]
    assert main(list(map(str, args))) == 0
    page = (out / "report.html").read_text()
    markdown = (out / "report.md").read_text()
    assert page.count("data:image/png;base64,") >= 3  # Fig. 4/5 of sumo and expert, GIRL's weights
    assert '<img src="figures' not in page and "http" not in page.split("<body>")[1]
    for name in ("fig45_sumo.png", "fig45_expert.png", "girl_weights.png"):
        assert (out / "figures" / name).stat().st_size > 10_000
        assert f"figures/{name}" in markdown
    for text in (page, markdown):
        assert "reinforce: absent" in text and "ddpg: absent" in text
        assert "apprentice replay --run" in text and "demonstrations" in text
    assert not list(out.rglob("*.partial*"))


def _run_copy(run, to):
    """A copy of the small run that a test may change (its inputs, no evaluation)."""
    to.mkdir()
    for name in ("demos.csv", "demos.json", "expert_policy.npz", "girl.json"):
        shutil.copyfile(run / name, to / name)
    return to


def test_a_bare_report_names_the_batch_it_evaluates_and_on_several_roads_the_family_test(
    run, limit_drop_scenario, tmp_path
):
    """The line a bare `report` prints before it evaluates names the batch file; on a run of several
    roads it says how that batch reads there and names the family test (before: "the default batch"
    alone, and a family run's report came from the shipped road's cases unannounced)."""
    from apprentice.cli.evaluate import first_evaluation_note
    from apprentice.evaluation.batch import FAMILY_BATCH
    from apprentice.evaluation.resolve import load_run

    one_road = first_evaluation_note(load_run(run), run / "evaluation")
    assert f"default batch {DEFAULT_BATCH} first" in one_road and "family" not in one_road
    roads = _run_copy(run, tmp_path / "roads")
    (roads / "config.toml").write_text(
        f'[scenario]\npaths = ["{DEFAULT_SCENARIO}", "{limit_drop_scenario.folder}"]\n'
    )
    note = first_evaluation_note(load_run(roads), roads / "evaluation")
    assert f"default batch {DEFAULT_BATCH} first" in note and "2 roads" in note
    assert f"--run {roads} --batch {FAMILY_BATCH} --out {roads / 'evaluation'}" in note
    assert FAMILY_BATCH.is_file()


@pytest.mark.slow  # among make test's five longest (pytest --durations): make test-all
def test_report_evaluates_first_when_the_run_has_no_evaluation(run, tmp_path, monkeypatch, capsys):
    """A bare `report` runs the default batch first, naming it; here the default batch is swapped for
    a tiny one."""
    import apprentice.evaluation.batch as evaluate

    tiny = tmp_path / "tiny.toml"
    tiny.write_text(f'[[case]]\nid = "road-60"\nspeed_kmh = 60\nscenario = "{DEFAULT_SCENARIO}"\n')
    monkeypatch.setattr(evaluate, "DEFAULT_BATCH", tiny)
    copy = _run_copy(run, tmp_path / "run")
    assert main(["report", "--run", str(copy), "--workers", "0"]) == 0
    assert f"evaluating the default batch {tiny} first" in capsys.readouterr().out
    assert (copy / "evaluation" / "evaluation.json").is_file()
    assert "data:image/png;base64," in (copy / "report" / "report.html").read_text()


def test_replay_writes_an_fcd_trajectory_and_a_plot(run, batch, tmp_path):
    args = ["replay", "--run", run, "--policy", "expert", "--case", "unseen-a150-v50"]
    assert main([*map(str, args), "--batch", str(batch), "--out", str(tmp_path)]) == 0
    root = ET.parse(tmp_path / "expert_unseen-a150-v50.fcd.xml").getroot()
    assert root.tag == "fcd-export"
    steps = root.findall("timestep")
    vehicles = [step.find("vehicle") for step in steps]
    assert len(steps) > 10 and all(v.get("id") == "ego" for v in vehicles)
    x = [float(v.get("x")) for v in vehicles]
    assert x == sorted(x) and float(vehicles[0].get("speed")) == pytest.approx(50 / 3.6, abs=0.01)
    assert {"y", "pos", "lane", "angle"} <= set(vehicles[0].attrib)
    assert (tmp_path / "expert_unseen-a150-v50.png").stat().st_size > 10_000


def test_replay_video_has_a_frame_per_state(run, batch, tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    pytest.importorskip("moviepy")
    args = ["replay", "--run", run, "--policy", "expert", "--case", "unseen-a150-v50", "--video"]
    assert main([*map(str, args), "--batch", str(batch), "--out", str(tmp_path)]) == 0
    states = len(ET.parse(tmp_path / "expert_unseen-a150-v50.fcd.xml").getroot().findall("timestep"))
    frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "expert_unseen-a150-v50.mp4"))
    assert frames == states and seconds == pytest.approx(states / 10, abs=0.2)


def test_replay_video_without_moviepy_is_one_line_and_exit_2(run, batch, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "moviepy", None)
    args = ["replay", "--run", run, "--policy", "expert", "--case", "unseen-a150-v50", "--video"]
    assert main([*map(str, args), "--batch", str(batch), "--out", str(tmp_path)]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "apprentice-drive[video]" in error, error
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("[[case]\nspeed_kmh = 50", "malformed TOML"),
        ('[[grid]]\nfamily = "seen"\nspeeds_kmh = [50]\napproach_m = [300]\nlimit = 3', "unknown key"),
        (
            '[[grid]]\nfamily = "seen"\nspeeds_kmh = [-5]\napproach_m = [300]',
            "speeds_kmh: must be in [1, 150] km/h",
        ),
        ("[[case]]\nspeed_kmh = 50\napproach_m = 300\nlimits = [[0, 60], [300, 40]]", "stop junction"),
        ('[[case]]\nspeed_kmh = 50\nscenario = "nowhere"', "does not exist"),
        ('name = "empty"', "no cases"),
    ],
)
def test_bad_batch_file_is_one_line_and_exit_2(run, tmp_path, capsys, text, problem):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    assert main(["evaluate", "--run", str(run), "--policies", "expert", "--batch", str(path)]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and str(path) in error and problem in error, error


@pytest.mark.parametrize(
    ("policies", "problem"),
    [("expert,nobody", "unknown policy 'nobody'"), ("reinforce", "absent"), ("missing.pt", "no such")],
)
def test_unknown_policy_or_missing_artifact_is_one_line_and_exit_2(run, capsys, policies, problem):
    assert main(["evaluate", "--run", str(run), "--policies", policies]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and problem in error, error


def test_missing_run_folder_is_exit_2(tmp_path, capsys):
    assert main(["report", "--run", str(tmp_path / "nope")]) == 2
    assert "no such run folder" in capsys.readouterr().err


def test_default_batch_is_the_widened_paper_test():
    batch = load_batch(DEFAULT_BATCH)
    families = [case.family for case in batch.cases]
    assert families.count("seen") == 45 and families.count("unseen") == 18
    assert len({case.case_id for case in batch.cases}) == 63
    seen = {(case.road.approach, round(case.initial_speed * 3.6)) for case in batch.cases[:45]}
    assert seen == {(a, v) for a in (200, 300, 400, 600, 800) for v in range(30, 71, 5)}
    assert load_batch(DEFAULT_BATCH) == batch  # the same seeds every time


def test_metrics_of_a_hand_made_episode():
    """Steps of 0.5 s from 20 m/s under a 16 m/s limit, the last braking at 0.6 g: values by hand."""
    t = np.arange(4) * 0.5
    v = np.array([20.0, 16.0, 15.0, 0.05])
    a = np.array([0.0, -4.0, -2.0, -0.6 * G])
    d_stop = np.array([30.0, 22.0, 14.5, 3.0])
    v_lim = np.full(4, 16.0)
    states = np.column_stack([t, v, a, d_stop, v_lim, v_lim, np.full(4, 1000.0)])
    metrics = trajectory_metrics(Trajectory(states, np.zeros(3), "stopped", 3.0), None)
    assert metrics["settle_time_s"] == pytest.approx(0.5)  # first at or below the limit at t = 0.5 s
    assert metrics["time_to_stop_s"] == pytest.approx(1.5)
    assert metrics["peak_overspeed"] == 0.0 and metrics["mean_overspeed"] == 0.0
    assert metrics["time_over_limit_share"] == pytest.approx(1 / 3)  # the first of three steps
    assert metrics["peak_jerk_ms3"] == pytest.approx(4.0 / 0.5)  # 0 → −4 m/s² in one step
    assert metrics["time_over_half_g_s"] == pytest.approx(0.5)
    assert metrics["peak_braking_ms2"] == pytest.approx(0.6 * G)
    assert not metrics["comfort_ok"] and metrics["stopped_in_window"] and not metrics["success"]
    assert np.isnan(metrics["return"])


class KillsItsWorkerAt50:
    """Coasts, but kills its own process at the start of a 50 km/h case (the first observation);
    given a `marker` file, only while that file exists."""

    def __init__(self, marker: str | None = None) -> None:
        self.marker = marker

    def __call__(self, obs: np.ndarray, rng: np.random.Generator) -> float:
        at_50 = abs(float(obs[0]) - 50.0 * KMH) < 1e-5  # obs are float32
        if at_50 and (self.marker is None or os.path.exists(self.marker)):
            os.kill(os.getpid(), signal.SIGKILL)
        return 0.0


@pytest.mark.slow  # among make test's five longest (pytest --durations): make test-all
def test_a_worker_killed_mid_episode_fails_only_its_case(run, batch, tmp_path):
    from apprentice.evaluation.resolve import PolicySpec, load_run
    from apprentice.evaluation.runner import evaluate

    spec = PolicySpec("killer", "killer", policy=KillsItsWorkerAt50())
    evaluation = evaluate(load_run(run), load_batch(batch), [spec], tmp_path / "out", workers=2)
    errors = dict(zip(evaluation.metrics["case_id"], evaluation.metrics["error"], strict=True))
    assert errors["road-60"] == ""
    assert errors["unseen-a150-v50"].startswith("WorkerError: ") and "died" in errors["unseen-a150-v50"]
    assert (tmp_path / "out" / "evaluation.json").is_file()


class KillsItsWorkerAt50InBatches(KillsItsWorkerAt50):
    """`KillsItsWorkerAt50` as a batch policy: a batch holding a 50 km/h start kills its worker."""

    def act_batch(self, obs: np.ndarray, rngs) -> np.ndarray:
        return np.array([self(row, rng) for row, rng in zip(obs, rngs, strict=True)])


@pytest.mark.slow  # a killed worker, in make test: test_a_worker_killed_mid_episode_fails_only_its_case
def test_a_worker_killed_in_a_road_batch_fails_only_its_case(run, batch, tmp_path):
    """The batch dies with its worker; its items then run one at a time, and only the killer's 50
    km/h case is lost."""
    from apprentice.evaluation.resolve import PolicySpec, load_run, resolve_policy
    from apprentice.evaluation.runner import evaluate

    the_run = load_run(run)
    killer = PolicySpec("killer", "killer", policy=KillsItsWorkerAt50InBatches())
    policies = [resolve_policy(the_run, "expert"), killer]
    evaluation = evaluate(the_run, load_batch(batch), policies, tmp_path / "out", workers=2)
    errors = evaluation.metrics.set_index(["policy", "case_id"])["error"]
    assert errors["killer", "unseen-a150-v50"].startswith("WorkerError: ")
    assert (errors.drop(("killer", "unseen-a150-v50")) == "").all()  # the expert shared its batch


class OneAtATime:
    """A batch policy without `act_batch`: the evaluation runs it one episode at a time."""

    def __init__(self, policy) -> None:
        self.policy = policy

    def __call__(self, obs: np.ndarray, rng: np.random.Generator) -> float:
        return self.policy(obs, rng)


def test_road_batches_give_the_tables_of_single_episodes(run, batch, tmp_path):
    """Three batch policies (two linear, one DDPG actor: one φ a step for all) share each road's
    batch; the same policies one episode at a time write the same files, byte for byte."""
    from agent.actor import DDPGPolicy
    from apprentice.evaluation.resolve import (
        PolicySpec,
        load_run,
        prepare_scenarios,
        resolve_policy,
    )
    from apprentice.evaluation.runner import evaluate, road_batches, work_items

    the_run = load_run(run)
    expert = resolve_policy(the_run, "expert")
    rng = np.random.default_rng(0)
    actor = DDPGPolicy(
        (rng.normal(0, 0.3, (8, 9)), rng.normal(0, 0.3, (1, 8))), (np.zeros(8), np.zeros(1))
    )
    learned = {"expert": expert.policy, "braver": expert.policy.with_theta(expert.policy.theta * 0.9)}
    learned["actor"] = actor
    outs = {}
    for kind, wrap in (("batched", lambda p: p), ("single", OneAtATime)):
        policies = [resolve_policy(the_run, "sumo")]
        policies += [PolicySpec(name, name, policy=wrap(p)) for name, p in learned.items()]
        cases, errors = prepare_scenarios(the_run, load_batch(batch).cases)
        units = road_batches(work_items(the_run, policies, cases, errors, [], None))
        assert [len(unit) for unit in units] == ([3, 3] if kind == "batched" else [])  # 2 roads
        outs[kind] = tmp_path / kind
        evaluate(the_run, load_batch(batch), policies, outs[kind], workers=0)
    for name in ("metrics.csv", "summary.csv", "style_cases.csv", "style.csv"):
        assert (outs["batched"] / name).read_text() == (outs["single"] / name).read_text(), name
    assert (load_metrics(outs["batched"] / "metrics.csv")["error"] == "").all()
    for name in ("expert", "braver", "actor", "reference"):
        ours, theirs = (load_trajectories(o / "trajectories" / f"{name}.npz") for o in outs.values())
        assert ours.keys() == theirs.keys() and len(ours) > 0
        for case_id, states in ours.items():
            np.testing.assert_array_equal(states, theirs[case_id])


def _sumo_and_killer(run, marker):
    from apprentice.evaluation.resolve import PolicySpec, load_run, resolve_policy

    the_run = load_run(run)
    killer = PolicySpec("killer", "killer", policy=KillsItsWorkerAt50(str(marker)))
    return the_run, [resolve_policy(the_run, "sumo"), killer]


@pytest.mark.slow  # a rerun that reuses, in make test: test_a_finished_evaluation_is_reused_...
def test_a_rerun_runs_only_the_failed_case_and_ends_with_a_clean_runs_results(run, batch, tmp_path):
    """The killer fails its 50 km/h case while the marker exists; rerun without it, the folder holds
    what a clean full evaluation writes, and the episodes that had run were not run again."""
    from apprentice.evaluation.runner import evaluate

    marker = tmp_path / "kill"
    the_run, policies = _sumo_and_killer(run, marker)
    clean, out = tmp_path / "clean", tmp_path / "out"
    evaluate(the_run, load_batch(batch), policies, clean, workers=2)
    marker.touch()
    failed = evaluate(the_run, load_batch(batch), policies, out, workers=2)
    assert list(failed.metrics["error"].str.startswith("WorkerError")).count(True) == 1
    untouched = ("sumo.npz", "reference.npz")
    mtimes = {name: (out / "trajectories" / name).stat().st_mtime_ns for name in untouched}
    marker.unlink()
    rerun = evaluate(the_run, load_batch(batch), policies, out, workers=2)
    assert (rerun.ran, rerun.reused) == (1, failed.ran - 1) and failed.reused == 0
    assert mtimes == {name: (out / "trajectories" / name).stat().st_mtime_ns for name in untouched}
    for name in ("metrics.csv", "summary.csv", "style_cases.csv", "style.csv"):
        assert (out / name).read_text() == (clean / name).read_text(), name
    for name in ("sumo.npz", "killer.npz", "reference.npz"):
        ours, theirs = (load_trajectories(f / "trajectories" / name) for f in (out, clean))
        assert ours.keys() == theirs.keys() and len(ours) > 0
        for case_id, states in ours.items():
            np.testing.assert_array_equal(states, theirs[case_id])
    account = json.loads((out / "evaluation.json").read_text())
    assert (account["reused"], account["ran"]) == (rerun.reused, 1)


def _evaluate_in_a_process(run, batch, marker, out) -> None:
    """`evaluate` with no workers: the killer's episode runs in this process and kills it."""
    from apprentice.evaluation.runner import evaluate

    the_run, policies = _sumo_and_killer(run, marker)
    evaluate(the_run, load_batch(batch), policies, out, workers=0)


@pytest.mark.slow
def test_a_killed_rerun_leaves_no_finished_evaluation(run, batch, tmp_path):
    import multiprocessing

    from apprentice.evaluation.rerun import inputs_fingerprint, reusable_results
    from apprentice.evaluation.runner import DEMOS_NAME, REFERENCE_KEY, evaluate

    marker, out = tmp_path / "kill", tmp_path / "out"
    marker.touch()
    the_run, policies = _sumo_and_killer(run, marker)
    fingerprint = inputs_fingerprint(the_run, load_batch(batch), policies)
    evaluate(the_run, load_batch(batch), policies, out, workers=2)
    names = ["sumo", "killer"]
    assert len(reusable_results(out, fingerprint, names, DEMOS_NAME, REFERENCE_KEY)) > 0
    rerun = multiprocessing.get_context("spawn").Process(
        target=_evaluate_in_a_process, args=(run, batch, marker, out)
    )
    rerun.start()
    rerun.join(timeout=300)
    assert rerun.exitcode == -signal.SIGKILL  # killed while it re-ran the failed case
    assert (out / "metrics.csv").is_file() and not (out / "evaluation.json").exists()
    assert reusable_results(out, fingerprint, names, DEMOS_NAME, REFERENCE_KEY) == {}


def test_a_finished_evaluation_is_reused_only_for_the_same_inputs_and_files(
    run, batch, evaluated, tmp_path, capsys
):
    from apprentice.evaluation.rerun import inputs_fingerprint, reusable_results
    from apprentice.evaluation.resolve import load_run, resolve_policies
    from apprentice.evaluation.runner import DEMOS_NAME, REFERENCE_KEY

    out = tmp_path / "evaluation"
    shutil.copytree(evaluated["two"], out)
    style = load_metrics(out / "style_cases.csv")
    episodes = len(load_metrics(out / "metrics.csv")) + (style["policy"] != DEMOS_NAME).sum() + 1
    args = ["evaluate", "--run", run, "--policies", "sumo,expert", "--batch", batch, "--out", out]
    args += ["--workers", 0]  # evaluated["two"] ran on 2: the workers are no input of the results
    assert main(list(map(str, args))) == 0
    assert f"rerun of {out}: {episodes} episodes reused, 0 re-run" in capsys.readouterr().out
    assert main([*map(str, args), "--full"]) == 0
    assert f"full evaluation: {episodes} episodes run" in capsys.readouterr().out
    for name in ("metrics.csv", "summary.csv", "style_cases.csv", "style.csv"):
        assert (out / name).read_text() == (evaluated["two"] / name).read_text(), name
    the_run = load_run(run)
    policies, _ = resolve_policies(the_run, ["sumo", "expert"])
    fingerprint = inputs_fingerprint(the_run, load_batch(batch), policies)
    names = ["sumo", "expert"]
    assert len(reusable_results(out, fingerprint, names, DEMOS_NAME, REFERENCE_KEY)) == episodes
    assert inputs_fingerprint(the_run, load_batch(batch), policies[:1]) != fingerprint
    edited = tmp_path / "edited.toml"
    edited.write_text(batch.read_text() + "# edited\n")
    assert inputs_fingerprint(the_run, load_batch(edited), policies) != fingerprint
    with (out / "style_cases.csv").open("a") as table:
        table.write("\n")  # a file changed since: not the evaluation that evaluation.json describes
    assert reusable_results(out, fingerprint, names, DEMOS_NAME, REFERENCE_KEY) == {}
