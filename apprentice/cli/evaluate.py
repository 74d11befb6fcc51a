"""`apprentice evaluate|report|replay`: policies on a batch of cases, the report, one case replayed.

    apprentice evaluate --run runs/family_rules [--policies sumo,expert] [--batch B.toml] [--full]
    apprentice report --run runs/family_rules [--out DIR]
    apprentice replay --run runs/shipped --policy expert --case seen-a400-v60 [--batch B.toml] [--video]

Evaluated again into a folder holding a finished evaluation of the same inputs, only the episodes whose
rows have an error run again (`--full`: all of them; `apprentice.evaluation.rerun`). Bad input (a broken
batch file, an unknown policy, a missing run artifact) is one line and exit code 2.

Each command holds the run's lock while it works (`apprentice.pipeline.run_lock`): two of them on one
run wait for each other (each result lands whole), and `train` refuses the run meanwhile. Each writes
only into a folder it made (an evaluation's or a report's marker), never through a symbolic link.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from apprentice.cli.backend_options import add_backend_options, chosen_backend
from apprentice.cli.commands import help_of
from apprentice.cli.flag_types import workers as workers_flag
from apprentice.cli.json_output import add_json_flag
from apprentice.pipeline import Run, run_lock
from sumo_net.env_inputs import STEP_LENGTH
from sumo_net.errors import InputError


def _policy_names(spec: str | None) -> list[str] | None:
    """`"sumo,expert"` → ["sumo", "expert"]; None (the flag not given) stays None: all the run has."""
    if spec is None:
        return None
    names = [name.strip() for name in spec.split(",") if name.strip()]
    if not names:
        raise InputError("--policies: give at least one policy, e.g. sumo,expert")
    return names


def run_evaluation(
    run_dir: Path, batch_path: Path, names, out: Path | None, workers: int | None, flags=None
):
    """What `evaluate` (and a bare `report`) does: the run and the batch read and checked, the
    backend of `flags` (`--backend`, `--address`) or of the run's config, then
    `apprentice.evaluation.service.evaluate_run` (`flags.full`: every episode again)."""
    from apprentice.evaluation.resolve import load_run, run_batch
    from apprentice.evaluation.service import evaluate_run

    run = load_run(run_dir)
    backend = chosen_backend(flags, run.config["run"])
    batch = run_batch(run, batch_path)  # a bad batch or flag is refused before the run is touched
    return evaluate_run(run, batch, names, out, workers, backend, getattr(flags, "full", False))


def _batch(path: Path | None) -> Path:
    """The batch file given, or the default batch (configs/batches/default.toml)."""
    from apprentice.evaluation.batch import DEFAULT_BATCH

    return DEFAULT_BATCH if path is None else path


def _evaluate(args: argparse.Namespace) -> dict:
    names = _policy_names(args.policies)
    evaluation = run_evaluation(args.run_dir, _batch(args.batch), names, args.out, args.workers, args)
    return {"summary": evaluation.summary, "headline": evaluation.headline, "wall_s": evaluation.wall_s}


def first_evaluation_note(run: Run, evaluation: Path) -> str:
    """What a bare `report` says before it evaluates the run: the batch file (the default one), and on
    a run of several roads how that batch reads there and the family test to evaluate instead (before,
    "the default batch" alone: a family run's report came from the shipped road's cases unannounced)."""
    from apprentice.evaluation.batch import FAMILY_BATCH

    note = f"{evaluation} holds no evaluation yet: evaluating the default batch {_batch(None)} first"
    roads = len(run.scenarios)
    if roads > 1:
        note += (
            f"; on this run's {roads} roads, those roads are its seen cases and the batch's own count "
            f"as unseen (the family test: apprentice evaluate --run {run.folder} --batch "
            f"{FAMILY_BATCH} --out {evaluation}, then report)"
        )
    return note


def _report(args: argparse.Namespace) -> None:
    from apprentice.evaluation.resolve import load_run
    from apprentice.evaluation.runner import EVALUATION_DIR
    from apprentice.report.build import check_report_folder, write_report

    run = load_run(args.run_dir)
    evaluation = args.evaluation if args.evaluation is not None else run.path(EVALUATION_DIR)
    out = args.out if args.out is not None else run.path("report")
    check_report_folder(out)  # before evaluating first
    with run_lock(run.folder, wait=True):  # the evaluation reported is the one made here
        if not (evaluation / "evaluation.json").is_file():
            print(first_evaluation_note(run, evaluation))
            run_evaluation(args.run_dir, _batch(None), None, evaluation, args.workers)
        html, markdown = write_report(run, evaluation, out)
    print(f"wrote {html} and {markdown}")


def _replay(args: argparse.Namespace) -> None:
    from apprentice.evaluation.resolve import load_run

    run = load_run(args.run_dir)
    with run_lock(run.folder, wait=True):  # it builds roads into the run's cache and writes RUN/replay
        _replay_case(run, args)


def _replay_case(run, args: argparse.Namespace) -> None:
    """`replay`'s work, holding the run's lock."""
    from apprentice.evaluation.replay import replay, write_fcd
    from apprentice.evaluation.resolve import prepare_scenarios, resolve_policy, run_batch, run_reward
    from apprentice.evaluation.results import trajectory_metrics
    from apprentice.evaluation.runner import WorkItem
    from apprentice.report.figures import replay_figure
    from sumo_net.render import moviepy_clip, write_video

    batch = run_batch(run, _batch(args.batch))
    case = batch.case(args.case)
    spec = resolve_policy(run, args.policy)
    (case,), errors = prepare_scenarios(run, [case])
    if case.case_id in errors:
        raise InputError(f"{batch.path}: case {case.case_id}: {errors[case.case_id]}")
    reward = run_reward(run)
    if args.video:
        moviepy_clip()  # before the episode: a missing extra is one line, at once
    trajectory, rows, frames = replay(WorkItem(spec.name, spec, case, reward), STEP_LENGTH, args.video)
    out = args.out if args.out is not None else run.path("replay")
    stem = f"{spec.name}_{case.case_id}"
    written = [write_fcd(out / f"{stem}.fcd.xml", rows)]
    written.append(replay_figure(trajectory, out / f"{stem}.png", f"{spec.name} on {case.case_id}"))
    if args.video:
        written.append(write_video(out / f"{stem}.mp4", frames, fps=1.0 / STEP_LENGTH))
    metrics = trajectory_metrics(trajectory, reward)
    print(
        f"{spec.name} on {case.case_id}: {metrics['outcome']} at {metrics['stop_distance_m']:.2f} m, "
        f"success {metrics['success']}, peak |a| {metrics['peak_abs_a_ms2']:.2f} m/s², "
        f"return {metrics['return']:.3f}"
    )
    print(f"wrote {', '.join(map(str, written))}")


def add_commands(commands) -> None:
    """Register `evaluate`, `report` and `replay` on the top-level sub-parsers; the policies their help
    names are the run's built-in ones (`apprentice.evaluation.resolve.builtin_policies`)."""
    from apprentice.evaluation.resolve import builtin_policies
    from apprentice.learners import policy_suffixes

    policies = f"{', '.join(builtin_policies())} or a {'/'.join(policy_suffixes())} file"
    batch_help = "batch TOML (default configs/batches/default.toml)"
    evaluate = commands.add_parser("evaluate", help=help_of("evaluate"))
    evaluate.add_argument("--run", dest="run_dir", type=Path, required=True, help="run folder")
    evaluate.add_argument(
        "--policies",
        help=f"comma-separated: {policies} each (default: sumo and every policy the run holds)",
    )
    evaluate.add_argument("--batch", type=Path, help=batch_help)
    evaluate.add_argument("--out", type=Path, help="output folder (default RUN/evaluation)")
    evaluate.add_argument(
        "--workers", type=workers_flag(), help="worker processes (default: the run's config)"
    )
    evaluate.add_argument(
        "--full",
        action="store_true",
        help="run every episode again, even into a finished evaluation of the same inputs "
        "(default: only the episodes whose rows have an error)",
    )
    add_backend_options(evaluate)
    add_json_flag(evaluate, _evaluate)

    report = commands.add_parser("report", help=help_of("report"))
    report.add_argument("--run", dest="run_dir", type=Path, required=True, help="run folder")
    report.add_argument("--out", type=Path, help="report folder (default RUN/report)")
    report.add_argument("--evaluation", type=Path, help="evaluation folder (default RUN/evaluation)")
    report.add_argument(
        "--workers", type=workers_flag(), help="worker processes, when it must evaluate first"
    )
    report.set_defaults(run=_report)

    replay_ = commands.add_parser("replay", help=help_of("replay"))
    replay_.add_argument("--run", dest="run_dir", type=Path, required=True, help="run folder")
    replay_.add_argument("--policy", required=True, help=policies)
    replay_.add_argument("--case", required=True, help="case id in the batch, e.g. seen-a400-v60")
    replay_.add_argument("--batch", type=Path, help=batch_help)
    replay_.add_argument("--out", type=Path, help="output folder (default RUN/replay)")
    replay_.add_argument(
        "--video", action="store_true", help="also an MP4 of the road picture (the `video` extra)"
    )
    replay_.set_defaults(run=_replay)
