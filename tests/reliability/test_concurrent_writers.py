"""Reliability: every writer of a run or an output folder holds its lock, so writers that meet never
lose or mix results. `evaluate`, `report` and `scenario sample` wait for one another (each result
lands whole); `train` refuses at once while another writer holds the run; the clean-up of partial
files never deletes a live writer's staging, nor follows a link, nor enters a hidden folder."""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from apprentice.evaluation.results import load_metrics
from sumo_net.family_folder import FAMILY_MARKER, MANIFEST
from sumo_net.files import remove_partials
from tests.conftest import ROOT
from tests.reliability.helpers import HANG_LIMIT_S, apprentice, assert_bad_input, wait_for


def assert_complete_evaluation(out: Path) -> dict:
    """evaluation.json's files are those it names (their sha256), and its policies those of the
    tables: one evaluation, whole, not a mix of two."""
    account = json.loads((out / "evaluation.json").read_text())
    for name, digest in account["outputs"].items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest, name
    names = [p["name"] for p in account["policies"]]
    assert list(dict.fromkeys(load_metrics(out / "metrics.csv")["policy"])) == names
    return account


def assert_consistent_report(folder: Path) -> None:
    """A whole report of one evaluation: its pages, and a figure for exactly the policies its header
    names (the header comes from evaluation.json, the figures from metrics.csv)."""
    assert sorted(p.name for p in folder.iterdir()) == [".apprentice-report", *sorted(REPORT)]
    markdown = (folder / "report.md").read_text()
    named = set(re.findall(r"`(\w+)` \(", markdown.split("Policies: ")[1].split(". Reward")[0]))
    assert {p.name for p in (folder / "figures").glob("fig45_*.png")} == {
        f"fig45_{name}.png" for name in named
    }


@pytest.mark.slow  # the SIGSTOP tests below catch the race at once, in the normal suite
@pytest.mark.parametrize("pairs", [2, 20], ids=["2", "20"])
def test_evaluate_and_report_pairs_on_one_run_all_complete(evaluated_run, batch, tmp_path, pairs):
    copy = shutil.copytree(evaluated_run, tmp_path / "run", symlinks=True)
    evaluate = ["evaluate", "--run", copy, "--batch", batch, "--workers", "0", "--full"]
    commands = []
    for i in range(pairs):
        commands += [[*evaluate, "--policies", "sumo" if i % 2 else "sumo,expert"]]
        commands += [["report", "--run", copy, "--out", copy / "reports" / str(i)]]
    limit_s = HANG_LIMIT_S * (1 + pairs // 2)  # they run one after the other
    with ThreadPoolExecutor(len(commands)) as threads:
        results = list(threads.map(lambda c: apprentice(*c, limit_s=limit_s), commands))
    for result in results:
        assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
        assert "wrote " in result.stdout.splitlines()[-1]
    assert_complete_evaluation(copy / "evaluation")
    for i in range(pairs):
        assert_consistent_report(copy / "reports" / str(i))
    assert not [p for p in copy.rglob("*") if p.name.endswith(".partial")]


REPORT = ("figures", "report.html", "report.md")


def _start(*args: object) -> subprocess.Popen:
    """The `apprentice` CLI in a process of its own, its output as text pipes."""
    command = [sys.executable, "-m", "apprentice.cli", *map(str, args)]
    environment = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        command, env=environment, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )


@pytest.mark.parametrize("second_writer", ["evaluate", pytest.param("report", marks=pytest.mark.slow)])
def test_a_second_writer_waits_for_an_evaluate_rather_than_mixing_its_files(
    evaluated_run, batch, tmp_path, second_writer
):
    copy = shutil.copytree(evaluated_run, tmp_path / "run", symlinks=True)
    evaluate = ["evaluate", "--run", copy, "--batch", batch, "--workers", "0", "--full"]
    first = _start(*evaluate, "--policies", "sumo,expert")
    second = None
    try:
        wait_for(lambda: not (copy / "evaluation" / "evaluation.json").exists(), first)
        first.send_signal(signal.SIGSTOP)  # paused in the middle of its evaluation
        if second_writer == "evaluate":
            second = _start(*evaluate, "--policies", "sumo")
        else:
            second = _start("report", "--run", copy, "--workers", "0")
        said = next((line for line in iter(second.stderr.readline, "") if "waiting for" in line), "")
        assert str(copy) in said and second.poll() is None, "it wrote meanwhile"
        first.send_signal(signal.SIGCONT)
        outputs = [p.communicate(timeout=HANG_LIMIT_S) for p in (first, second)]
    finally:
        first.send_signal(signal.SIGCONT)
        for process in (first, second):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait()
    assert [first.returncode, second.returncode] == [0, 0], [err for _, err in outputs]
    account = assert_complete_evaluation(copy / "evaluation")
    if second_writer == "evaluate":  # it ran second: its tables are the ones left
        assert [p["name"] for p in account["policies"]] == ["sumo"]
    else:  # the report of the whole evaluation that it waited for
        assert_consistent_report(copy / "report")
        assert (copy / "report" / "figures" / "fig45_expert.png").is_file()


def test_two_samples_into_one_folder_make_one_family_and_one_refusal(small_family, tmp_path):
    out, cache = tmp_path / "family", tmp_path / "cache"
    args = ["scenario", "sample", small_family, "--n", "2", "--out", out, "--cache", cache]
    with ThreadPoolExecutor(2) as threads:
        results = list(threads.map(lambda seed: apprentice(*args, "--seed", seed), [1, 2]))
    assert sorted(r.returncode for r in results) == [0, 2], [r.stderr for r in results]
    refused = next(r for r in results if r.returncode == 2)
    assert (
        refused.stderr.strip()
        .splitlines()[-1]
        .endswith("already holds a family (use --force to replace it)")
    )
    made = next(r for r in results if r.returncode == 0)
    manifest = json.loads((out / MANIFEST).read_text())
    assert str(manifest["seed"]) == made.args[-1]
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [FAMILY_MARKER, MANIFEST, "family.toml", "road-000", "road-001"]
    )


@pytest.mark.slow  # among make test's five longest (pytest --durations): make test-all
def test_train_leaves_a_running_reports_staging_alone(evaluated_run, tmp_path):
    copy = shutil.copytree(evaluated_run, tmp_path / "run", symlinks=True)
    report = _start("report", "--run", copy)
    staging = lambda: [p for p in copy.glob(".report.*.partial") if p.is_dir()]  # noqa: E731
    try:
        wait_for(lambda: bool(staging()), report)
        report.send_signal(signal.SIGSTOP)  # the report paused with its staging folder in the run
        train = apprentice("train", "summary", "--run", copy)
        report.send_signal(signal.SIGCONT)
        stdout, stderr = report.communicate(timeout=HANG_LIMIT_S)
    finally:
        report.send_signal(signal.SIGCONT)
        if report.poll() is None:
            report.kill()
            report.wait()
    assert_bad_input(train, str(copy), "run folder is in use by another process")
    assert report.returncode == 0 and "Traceback" not in stderr, stderr
    assert (copy / "report" / "report.html").is_file() and "wrote" in stdout and not staging()


def test_the_clean_up_follows_no_link_and_enters_no_hidden_folder(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    (elsewhere / ".x.partial").mkdir(parents=True)  # someone else's, behind a link
    folder = tmp_path / "run"
    (folder / ".git" / "objects").mkdir(parents=True)
    (folder / ".git" / "objects" / ".pack.partial").write_text("git's own\n")
    (folder / "scenarios").symlink_to(elsewhere)
    (folder / ".y.partial").symlink_to(elsewhere)
    (folder / "reinforce").mkdir()
    (folder / "reinforce" / ".policy.npz.abc.partial").write_bytes(b"half")
    (folder / ".report.def.partial").mkdir()
    removed = remove_partials(folder)
    assert removed == [
        folder / ".report.def.partial", folder / "reinforce" / ".policy.npz.abc.partial"
    ]  # fmt: skip
    assert (elsewhere / ".x.partial").is_dir() and (folder / ".y.partial").is_symlink()
    assert (folder / ".git" / "objects" / ".pack.partial").is_file()
