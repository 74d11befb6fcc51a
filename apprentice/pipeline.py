"""`make train`: the paper's pipeline as stages that read files and write files under `runs/<name>/`.

    demos → policy (MLE expert, stop check) → girl → reinforce → ddpg → summary

The learners' stages (policy, reinforce, ddpg) are the learner registry's (`apprentice.learners`):
`stages` and `stage_table` list them in its order, before GIRL those that do not read its reward.
Each stage records a fingerprint of what it read (its config section, the code defaults of a learner
whose section starts empty, its input files, and the files outside the run it copies: a set of one's
own, `[demos] path`) in
`stages.json`; a rerun skips a stage whose fingerprint is unchanged and whose outputs exist, so editing
one section of the config reruns that stage and the ones after it. The config is copied into the run.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import MISSING, dataclass, fields
from functools import cached_property
from pathlib import Path
from typing import Any

import pandas as pd

from apprentice import learners
from apprentice.config import CONFIGS, load_config, scenario_folders
from apprentice.learners import EXPERT_FILE, GIRL_FILE
from sumo_net.errors import InputError
from sumo_net.files import atomic_write, locked, remove_partials, write_csv, write_json
from sumo_net.pools import Backend, use_backend

DEFAULT_CONFIG = CONFIGS / "family_rules.toml"  # `make train`: the rules as reward terms, on a family
SHIPPED_CONFIG = CONFIGS / "shipped.toml"  # the same pipeline on the shipped single road


@dataclass
class Run:
    """One run folder and its config."""

    folder: Path
    config: dict[str, dict[str, Any]]

    def path(self, name: str) -> Path:
        return self.folder / name

    @cached_property
    def scenarios(self) -> list[str]:
        """The run's road folders (`[scenario]`: one, a list, or a family's roads built through the
        road cache, `apprentice.config.scenario_folders`)."""
        from sumo_net.env import DEFAULT_SCENARIO

        section = self.config["scenario"]
        if not (section.get("paths") or section.get("family")):
            return [section.get("path") or str(DEFAULT_SCENARIO)]
        return [str(folder) for folder in scenario_folders(section, workers=self.workers)]

    @property
    def scenario(self) -> str:
        """The run's first road: its car, its style presets and the evaluation's reference."""
        return self.scenarios[0]

    @property
    def roads(self) -> str | tuple[str, ...]:
        """What the stages' `scenario` takes: the one folder, or every road's folder."""
        return self.scenario if len(self.scenarios) == 1 else tuple(self.scenarios)

    @property
    def workers(self) -> int:
        return int(self.config["run"]["workers"])

    @property
    def own_demos(self) -> list[str]:
        """The sets of one's own that `[demos]` names (`path` or `paths`), empty when it generates."""
        section = self.config["demos"]
        return list(section.get("paths") or ([section["path"]] if section.get("path") else []))


def _fingerprint(run: Run, step: Stage) -> str:
    """sha256 over the config sections a stage reads, the code defaults of the settings that fill in
    what a section leaves out (`Stage.defaults_of`), and its input files (names and bytes): a new code
    default reruns the stage as an edited config would."""
    digest = hashlib.sha256()
    read = {s: run.config[s] for s in step.sections}
    if step.defaults_of:
        read["defaults"] = _code_defaults(learners.attribute(step.defaults_of))
    digest.update(json.dumps(read, sort_keys=True, default=str).encode())
    for name in step.inputs:
        digest.update(name.encode())
        digest.update(run.path(name).read_bytes())
    for path in step.sources(run):
        digest.update(str(path).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _code_defaults(settings: type) -> dict[str, Any]:
    """A settings dataclass's default field values (those without a default are left out)."""
    values = {}
    for field in fields(settings):
        if field.default is not MISSING:
            values[field.name] = field.default
        elif field.default_factory is not MISSING:
            values[field.name] = field.default_factory()
    return values


# -- the stages -----------------------------------------------------------------------------------


def stage_demos(run: Run) -> None:
    """The run's `demos.csv`: a set of one's own copied in (`irl.demos.own_sets.copy_own_sets`), or
    SUMO's drivers' set generated (`irl.demos.generate.generate_demos`)."""
    from irl.demos.generate import DemoSpec, generate_demos
    from irl.demos.own_sets import copy_own_sets

    out = run.path("demos.csv")
    if run.own_demos:
        demos = copy_own_sets(run.own_demos, run.scenarios, out)
        drivers = demos.rows["driver"].nunique()
        print(
            f"copied {', '.join(run.own_demos)} to {out}: {demos.n_episodes} episodes, "
            f"{len(demos.rows)} rows, {drivers} driver(s)"
        )
        return
    c = run.config["demos"]
    spec = DemoSpec(
        c["style"], int(c["episodes"]), int(c["bad"]), tuple(c["speeds_kmh"]), int(c["seed"]),
        run.roads,
    )  # fmt: skip
    print(generate_demos(spec, run.workers, out, ["apprentice", *sys.argv[1:]]).describe(out))


def stage_policy(run: Run) -> None:
    """The expert θ_E by maximum likelihood on the demonstrations (behaviour cloning), and its stop
    check: `irl.expert_fit.fit_checked_expert`."""
    from irl.expert_fit import fit_checked_expert
    from irl.policy_io import ExpertClass

    c = run.config["expert"]
    policy_class = ExpertClass(c["policy"], tuple(c["hidden"]), c["seed"])
    expert = fit_checked_expert(
        run.path("demos.csv"), c["fit_on"], run.workers, run.scenarios, policy_class
    )
    expert.policy.save(run.path(EXPERT_FILE))
    write_csv(run.path("expert_check.csv"), expert.check)
    verdict = "passes" if expert.passes else "fails"
    print(f"  expert: R² {expert.fit.r2:.3f}, σ {expert.policy.sigma:.3f}; the stop check {verdict}")
    table = expert.check.to_string(index=False, float_format=lambda x: f"{x:.2f}")
    print("  " + table.replace("\n", "\n  "))
    if len(run.scenarios) > 1:
        per_road = expert.check.groupby("road")["success"].agg(["sum", "count"])
        passed = ", ".join(f"{road}: {int(n)}/{int(m)}" for road, (n, m) in per_road.iterrows())
        print(f"  stop check successes per road: {passed}")


def stage_girl(run: Run) -> None:
    from irl.reward_fit import GirlSettings, fit_reward, format_girl

    settings = GirlSettings(**run.config["girl"])
    summary = fit_reward(run.path("demos.csv"), run.path(EXPERT_FILE), settings, run.workers)
    write_json(run.path(GIRL_FILE), summary)
    print(format_girl(summary))


def stage_reinforce(run: Run, resume: bool = False) -> None:
    """REINFORCE from θ_E on the recovered reward (`agent.reinforce`), and its Fig. 3."""
    from agent.reinforce import ReinforceConfig, train_reinforce
    from irl.policy_io import load_gaussian_policy
    from irl.reward import Reward

    config = ReinforceConfig(**run.config["reinforce"], workers=run.workers, scenario=run.roads)
    reward = Reward.from_girl(run.path(GIRL_FILE))
    expert = load_gaussian_policy(run.path(EXPERT_FILE))
    _, log = train_reinforce(config, reward, expert, run.path("reinforce"), resume=resume)
    from apprentice.report.figures import reinforce_curves

    reinforce_curves(log, run.path(learners.by_stage("reinforce").curves))
    print(f"  REINFORCE: {len(log)} iterations, final mean return {log['mean_return'].iloc[-1]:.3f}")


def stage_ddpg(run: Run, resume: bool = False) -> None:
    """DDPG on the recovered reward at GIRL's γ (`agent.ddpg`), and its Fig. 3."""
    from agent.ddpg import DDPGConfig, train_ddpg
    from apprentice.report.figures import ddpg_curves
    from irl.reward import Reward
    from irl.reward_fit import girl_gamma

    # Departure from Table I (γ = 0.99; `[ddpg] gamma = 0.99` restores it): DDPG trains at GIRL's γ,
    # the one under which the expert is optimal for the recovered ω (docs/learners.md#ddpg).
    settings = {"gamma": girl_gamma(run.path(GIRL_FILE)), **run.config["ddpg"]}
    config = DDPGConfig(**settings, scenario=run.roads)
    reward = Reward.from_girl(run.path(GIRL_FILE))
    result = train_ddpg(config, reward, run.path("ddpg"), resume=resume)
    ddpg_curves(result.log, run.path(learners.by_stage("ddpg").curves))
    print(f"  DDPG: {result.stop_reason}")


def policy_files(run: Run) -> dict[str, Path]:
    """The run's trained policies by learner name (`apprentice.learners`: those that exist)."""
    candidates = {entry.name: run.path(entry.policy_file) for entry in learners.LEARNERS}
    return {name: path for name, path in candidates.items() if path.exists()}


def stage_summary(run: Run) -> None:
    """Each policy from each `[summary]` speed on each of the run's roads, made fair on it
    (`sumo_net.trajectory.fair_start`); start i on road r has seed r·len(speeds) + i; a `road` column
    (index into the run's roads) when there are several."""
    from sumo_net.pools import make_pool
    from sumo_net.ranges import KMH, kmh
    from sumo_net.rollout import Case
    from sumo_net.scenario import Scenario
    from sumo_net.trajectory import fair_start_on, success

    speeds = [float(s) for s in run.config["summary"]["speeds_kmh"]]
    roads = [Scenario.load(folder) for folder in run.scenarios]
    starts = [(r, fair_start_on(s * KMH, roads[r])) for r in range(len(roads)) for s in speeds]
    records = []
    with make_pool(run.workers) as pool:
        for name, path in policy_files(run).items():
            cases = [Case(v0, seed=i, scenario=run.scenarios[r]) for i, (r, v0) in enumerate(starts)]
            policy = learners.load_policy_file(path)
            for (road, v0), trajectory in zip(starts, pool.run(policy, cases), strict=True):
                verdict = success(trajectory)
                records.append(
                    {
                        "policy": name,
                        **({"road": road} if len(run.scenarios) > 1 else {}),
                        "start_kmh": kmh(v0),
                        "outcome": trajectory.outcome,
                        "stop_m": trajectory.d_final,
                        "success": verdict.success,
                        "settle_s": verdict.settle_time,
                        "peak_abs_a": verdict.peak_abs_acceleration,
                    }
                )
    table = pd.DataFrame.from_records(records)
    write_csv(run.path("summary.csv"), table)
    print("  " + table.to_string(index=False, float_format=lambda x: f"{x:.2f}").replace("\n", "\n  "))
    if len(run.scenarios) > 1:
        rates = table.groupby("policy", sort=False)["success"].mean()
        print("  success over the roads: " + ", ".join(f"{p} {100 * r:.0f} %" for p, r in rates.items()))


@dataclass(frozen=True)
class Stage:
    """One stage: what runs it, the config sections and the run files it reads (its fingerprint),
    and the files it writes (paths relative to the run)."""

    run: Callable[[Run, bool], None]
    """`run(run, resume)`: the stage's work (`resume`: continue from checkpoints where it keeps any)."""
    sections: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    defaults_of: str = ""
    """"module:attribute" of the settings dataclass whose defaults fill in what its section leaves out
    (a learner with `plain_defaults`), "" for none."""
    sources: Callable[[Run], list[Path]] = lambda run: []
    """The files outside the run the stage reads (its fingerprint follows their bytes)."""


def _method_stage(function: Callable[[Run], None]) -> Callable[[Run, bool], None]:
    """A stage with nothing to resume: `resume` does not reach it."""
    return lambda run, resume: function(run)


def _learner_stage(entry: learners.Learner) -> Stage:
    """A learner's stage (`apprentice.learners`): its train function, its section and input files
    fingerprinted, its policy file the output."""
    train = learners.attribute(entry.train)
    work = (lambda run, resume: train(run, resume=resume)) if entry.resumes else _method_stage(train)
    defaults_of = entry.settings if entry.plain_defaults else ""
    return Stage(work, (entry.section,), entry.inputs, (entry.policy_file,), defaults_of)


def stage_table() -> dict[str, Stage]:
    """Every stage by name, in the order `train all` runs them (`apprentice.learners.stage_order`):
    demos, the learners that do not read `GIRL_FILE`, girl, the others, summary (which drives every
    learner's policy)."""
    policies = tuple(entry.policy_file for entry in learners.LEARNERS)
    method = {
        "demos": Stage(
            _method_stage(stage_demos), ("scenario", "demos"), (), ("demos.csv",), "", _own_files
        ),
        "girl": Stage(_method_stage(stage_girl), ("girl",), ("demos.csv", EXPERT_FILE), (GIRL_FILE,)),
        "summary": Stage(_method_stage(stage_summary), ("summary",), policies, ("summary.csv",)),
    }
    return {
        name: method[name] if name in method else _learner_stage(learners.by_stage(name))
        for name in learners.stage_order()
    }


def _own_files(run: Run) -> list[Path]:
    """The demos stage's files outside the run: each own set's CSV and sidecar (`[demos] path`)."""
    from irl.demos.own_sets import own_set_files

    return own_set_files(run.own_demos)


def stage_names() -> tuple[str, ...]:
    """The stages' names in the order `train all` runs them (`stage_table`'s keys)."""
    return learners.stage_order()


def run_lock(folder: str | Path, wait: bool) -> AbstractContextManager[None]:
    """The lock of a run folder (`.lock` in it), held by every command that writes into the run or
    reads what it writes: `train` (the whole pipeline, `wait` False: a second one is refused at once
    with one line, as a pipeline takes minutes to hours), and `evaluate`, `report` and `replay`
    (`wait` True: they run one after the other, each saying on stderr that it waits). So the clean-up
    of partial files under it (`train`'s `remove_partials`) can never delete a live writer's staging:
    every writer of the run holds this lock while it writes."""
    return locked(folder, wait=wait, what="run folder")


def train(
    config_path: str | Path,
    stages: list[str],
    run_dir: str | Path | None = None,
    resume: bool = False,
    force: bool = False,
    backend: Backend | None = None,
) -> Run:
    """Run `stages` in order, skipping those whose inputs did not change since they last ran.

    The whole config is checked, the roads of `[scenario]` found (a family's built) and a set of
    one's own checked against them (`[demos] path`, when the demos stage is to run), before the run
    folder is touched; the folder is then locked (`run_lock`: a second `train`, or one while an
    `evaluate` or `report` of the run is writing, refuses at once) and the temporary files of a killed
    earlier writer are removed. The pools run on `backend` (None: the
    config's `[run] backend`).
    """
    config_path = Path(config_path)
    config = load_config(config_path)
    backend = backend or Backend(config["run"]["backend"], config["run"]["address"])
    backend.check()
    folder = Path(run_dir) if run_dir is not None else Path("runs") / config["run"]["name"]
    run = Run(folder, config)
    _ = run.scenarios
    if run.own_demos and "demos" in stages:
        from irl.demos.own_sets import check_own_sets

        check_own_sets(run.own_demos, run.scenarios)
    folder.mkdir(parents=True, exist_ok=True)
    with run_lock(folder, wait=False):
        remove_partials(folder)
        text = config_path.read_text()
        atomic_write(folder / "config.toml", lambda f: f.write(text))
        with use_backend(backend):
            timings = _run_stages(run, stages, resume, force)
    if timings:
        print("stage times: " + ", ".join(f"{k} {v:.1f} s" for k, v in timings.items()), file=sys.stderr)
    return run


def _run_stages(run: Run, stages: list[str], resume: bool, force: bool) -> dict[str, float]:
    """Each stage in turn unless unchanged (`stages.json`); the seconds of those that ran."""
    record_path = run.path("stages.json")
    record = json.loads(record_path.read_text()) if record_path.exists() else {}
    timings = {}
    table = stage_table()
    for stage in stages:
        step = table[stage]
        missing = [name for name in step.inputs if not run.path(name).exists()]
        if missing:
            raise InputError(
                f"{run.folder}: stage {stage} needs {', '.join(missing)}: run the stages before it"
            )
        fingerprint = _fingerprint(run, step)
        done = all(run.path(name).exists() for name in step.outputs)
        if done and record.get(stage, {}).get("fingerprint") == fingerprint and not force:
            print(f"[{stage}] unchanged, skipped")
            continue
        print(f"[{stage}]", flush=True)
        start = time.perf_counter()
        step.run(run, resume)
        timings[stage] = time.perf_counter() - start
        record[stage] = {"fingerprint": fingerprint, "seconds": timings[stage]}
        write_json(record_path, record)
        print(f"[{stage}] done in {timings[stage]:.1f} s", flush=True)
    return timings
