"""Batch evaluation: every policy on every case of a batch, in worker processes, with metrics per case.

A batch (TOML, `load_batch`) lists cases, as grids or one by one. A case is a scenario (a folder, or a
road built from parameters: approach length, limits, stop type) and an initial speed; built roads are
cached under `runs/<name>/scenarios/<hash of the parameters>/` and built once. Policies: `sumo` (SUMO's
driver model in the demonstrator's style preset, without per-episode draws: the reference), `expert`
(the MLE policy: behaviour cloning), `reinforce`, `ddpg`, or a policy file (.npz/.pt); every one acts
deterministically.

`evaluate` runs whole episodes on `RolloutPool` workers. Each case carries its own seed, so the numbers
do not depend on the number of workers; a case that fails (a broken scenario) comes back as a record
with its error, and the others still run. It writes, under the evaluation folder:

    metrics.csv (+ metrics.parquet when pyarrow is importable)   one row per policy and case
    summary.csv                                                   per policy and family (seen / unseen)
    style_cases.csv, style.csv   the demonstrations against each policy on the demonstrations' cases
    trajectories/<policy>.npz, trajectories/reference.npz        the states, for the figures
    evaluation.json                                               what ran; written last (complete)
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import tomllib
import xml.etree.ElementTree as ET
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from apprentice.config import defaults, load_config
from apprentice.pipeline import ROOT, Run, policy_files
from irl.reward import Reward
from irl.reward_features import FEATURE_NAMES
from sumo_net.dynamics import G, VehicleParams
from sumo_net.env import STATE_FIELDS, StopSignEnv
from sumo_net.errors import InputError, check_known_keys
from sumo_net.files import atomic_write, write_csv, write_json
from sumo_net.rollout import Case, Policy, RolloutPool, run_episode
from sumo_net.scenario import EGO_ID, Scenario, ScenarioError
from sumo_net.trajectory import STOP_WINDOW, Trajectory, success

KMH = 1.0 / 3.6
"""m/s per km/h: batch files and tables speak km/h, everything inside m/s."""

DEFAULT_BATCH = ROOT / "configs" / "batches" / "default.toml"
EVALUATION_DIR = "evaluation"
"""The evaluation folder inside a run (the default of `--out`)."""
SCENARIO_CACHE = "scenarios"
"""Built scenarios inside a run: `<run>/scenarios/<hash>/`."""

EVAL_GAMMA = 0.99
"""Discount of the returns reported under the recovered reward (DDPG's γ, Table I)."""

BUILTIN_POLICIES = ("sumo", "expert", "reinforce", "ddpg")
REFERENCE_SPEED = 60.0 * KMH
"""The reference trajectory: the SUMO driver from 60 km/h on the run's training road (Fig. 4/5)."""
REFERENCE_CASE = "reference-v60"

STYLE_CASES = 30
"""Good demonstrations (spread over their initial speeds) the policies are compared with on the same
starts; all 120 would triple the evaluation's cost for little more information."""
DEMOS_NAME = "demonstrations"
"""The `policy` of the demonstrations' own rows in style_cases.csv."""

CRUISE_QUANTILE = 0.9
"""Cruise speed = this quantile of v / v_lim once settled: the speed a driver holds, robust to the
acceleration phase of a slow start and the braking at the end."""
HALF_G = 0.5 * G
"""The paper's comfort kink (m/s²): ϕ3's critical value, the red lines of Fig. 4/5."""

METRIC_COLUMNS = (
    "policy", "case_id", "family", "scenario", "approach_m", "initial_speed_kmh", "outcome", "steps",
    "stop_distance_m", "time_to_stop_s", "settle_time_s", "peak_overspeed", "mean_overspeed",
    "time_over_limit_share", "cruise_ratio", "peak_braking_ms2", "peak_abs_a_ms2", "peak_jerk_ms3",
    "time_over_half_g_s", "return", *(f"return_{name}" for name in FEATURE_NAMES),
    "success", "stopped_in_window", "speed_ok", "comfort_ok", "error",
)  # fmt: skip
"""metrics.csv's columns. Shares are fractions (0.05 = 5 %); settle time is NaN for starts at or below
the limit; time to stop is NaN when the car did not come to rest."""


# -- batches -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RoadSpec:
    """A road for `sumo_net.build.build_scenario`: positions in m from the start, limits in m/s."""

    approach: float
    after: float = 100.0
    limits: tuple[tuple[float, float], ...] = ((0.0, 60.0 * KMH),)
    stop_type: str = "priority_stop"

    def layout(self, vehicle: VehicleParams):
        """The `RoadLayout` of this road with the run's vehicle (raises InputError for bad values)."""
        from sumo_net.build import RoadLayout

        return RoadLayout(
            self.approach, self.after, self.limits, stop_type=self.stop_type, vehicle=vehicle
        )

    def key(self, vehicle: VehicleParams) -> str:
        """Hash of the parameters (and the vehicle): the road's folder name in the scenario cache."""
        data = {"road": asdict(self), "vehicle": vehicle.as_dict()}
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class EvalCase:
    """One case of a batch: a road (built) or a scenario folder, and an initial speed (m/s)."""

    case_id: str
    family: str
    initial_speed: float
    seed: int
    road: RoadSpec | None = None
    scenario: str | None = None
    """The scenario folder: given in the batch, or the cache folder once `prepare_scenarios` built it."""

    @property
    def approach(self) -> float:
        """Nominal distance (m) from the start to the stop line (NaN for a scenario folder)."""
        return self.road.approach if self.road is not None else math.nan


@dataclass(frozen=True)
class Batch:
    """A batch file's cases."""

    path: Path
    name: str
    seed: int
    cases: tuple[EvalCase, ...]

    def case(self, case_id: str) -> EvalCase:
        """The case `case_id`; InputError listing some known ids if there is none."""
        for case in self.cases:
            if case.case_id == case_id:
                return case
        known = ", ".join(c.case_id for c in self.cases[:5])
        raise InputError(
            f"{self.path}: no case {case_id!r} (e.g. {known}, ... {len(self.cases)} in all)"
        )


_TOP_KEYS = ("name", "description", "seed", "grid", "case")
_ROAD_KEYS = ("approach_m", "after_m", "limits", "stop_type")
_GRID_KEYS = ("family", "speeds_kmh", "scenario", *_ROAD_KEYS)
_CASE_KEYS = ("id", "family", "speed_kmh", "scenario", *_ROAD_KEYS)


def load_batch(path: str | Path) -> Batch:
    """Read and check a batch file; any problem is an InputError naming the file and the entry.

    The cases come in the order of the file's grids, then of its single cases.

    ```toml
    name = "default"          # optional
    seed = 0                  # optional: each case's seed derives from it and the case id
    [[grid]]                  # speeds × approach lengths (or × one scenario folder)
    family = "seen"
    speeds_kmh = [30, 45, 60]
    approach_m = [200, 400]
    limits = [[0, 60]]        # [position m from the start, limit km/h], optional (default 60 km/h)
    stop_type = "priority_stop"   # or "allway_stop", optional
    after_m = 100             # road after the stop line (m), optional
    [[case]]                  # one case: a built road or a scenario folder (relative to this file)
    id = "my-road-50"         # optional
    speed_kmh = 50
    scenario = "../../sumo_net/scenarios/default"
    ```
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such batch file") from None
    except OSError as error:
        raise InputError(f"{path}: cannot read the batch file ({error.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: malformed TOML ({error})") from None
    _check_keys(path, "the batch file", data, _TOP_KEYS)
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"{path}: seed must be a non-negative integer, got {seed!r}")
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise InputError(f"{path}: name must be a string, got {name!r}")
    grids, singles = data.get("grid", []), data.get("case", [])
    for key, tables in (("grid", grids), ("case", singles)):
        if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
            raise InputError(f"{path}: {key} must be tables: write [[{key}]]")
    cases: list[EvalCase] = []
    for number, grid in enumerate(grids, start=1):
        cases += _grid_cases(path, f"[[grid]] #{number}", grid, seed)
    for number, table in enumerate(singles, start=1):
        cases.append(_single_case(path, f"[[case]] #{number}", table, seed, number))
    if not cases:
        raise InputError(f"{path}: no cases (add [[grid]] or [[case]] tables)")
    seen: set[str] = set()
    for case in cases:
        if case.case_id in seen:
            raise InputError(
                f"{path}: duplicate case id {case.case_id!r} (give the entries other families)"
            )
        seen.add(case.case_id)
    return Batch(path, name, seed, tuple(cases))


def _check_keys(path: Path, where: str, table: Mapping[str, Any], known: Sequence[str]) -> None:
    check_known_keys(table, known, f"key(s) in {where}", str(path))


def _positive(path: Path, where: str, key: str, value: Any) -> float:
    """A positive finite number, or an InputError naming the entry."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not (0 < value < math.inf):
        raise InputError(f"{path}: {where}: {key} must be a positive number, got {value!r}")
    return float(value)


def _speed(path: Path, where: str, key: str, value: Any) -> float:
    """An initial speed in km/h, checked, as m/s."""
    kmh = _positive(path, where, key, value)
    if not 1.0 <= kmh <= 150.0:
        raise InputError(f"{path}: {where}: {key} {kmh:g} km/h is outside 1–150 km/h")
    return kmh * KMH


def _family(path: Path, where: str, value: Any, default: str | None) -> str:
    if value is None and default is not None:
        return default
    if not isinstance(value, str) or not value.replace("-", "").replace("_", "").isalnum():
        raise InputError(
            f"{path}: {where}: family must be a word (letters, digits, - or _), got {value!r}"
        )
    return value


def _limits(path: Path, where: str, value: Any) -> tuple[tuple[float, float], ...]:
    """`[[0, 60], [150, 40]]` (position m, limit km/h) → ((0, 16.67), (150, 11.11)) in m, m/s."""
    pairs = value if isinstance(value, list) else None
    ok = bool(pairs) and all(
        isinstance(p, list)
        and len(p) == 2
        and all(isinstance(x, int | float) and not isinstance(x, bool) for x in p)
        for p in pairs
    )
    if not ok:
        raise InputError(
            f"{path}: {where}: limits must be [[position m, limit km/h], ...], e.g. [[0, 60], [150, 40]]"
        )
    return tuple((float(p), float(kmh) * KMH) for p, kmh in pairs)


def _road(path: Path, where: str, table: Mapping[str, Any], approach: Any) -> RoadSpec:
    road = RoadSpec(
        approach=_positive(path, where, "approach_m", approach),
        after=_positive(path, where, "after_m", table.get("after_m", 100.0)),
        limits=_limits(path, where, table.get("limits", [[0, 60]])),
        stop_type=table.get("stop_type", "priority_stop"),
    )
    try:
        road.layout(VehicleParams())
    except InputError as error:
        raise InputError(f"{path}: {where}: {error}") from None
    return road


def _scenario_folder(path: Path, where: str, table: Mapping[str, Any]) -> str:
    value = table["scenario"]
    given = sorted(set(_ROAD_KEYS) & set(table))
    if given:
        raise InputError(f"{path}: {where}: give scenario or {', '.join(given)}, not both")
    if not isinstance(value, str) or not value:
        raise InputError(f"{path}: {where}: scenario must be a folder path, got {value!r}")
    folder = (path.parent / value).resolve()
    if not folder.exists():
        raise InputError(f"{path}: {where}: scenario {value!r} does not exist ({folder})")
    return str(folder)


def _seed(batch_seed: int, case_id: str) -> int:
    """A case's seed: from the batch seed and its id, so it does not depend on the case's place."""
    return (batch_seed * 1_000_003 + zlib.crc32(case_id.encode())) % 2**31


def _grid_cases(path: Path, where: str, grid: Mapping[str, Any], seed: int) -> list[EvalCase]:
    _check_keys(path, where, grid, _GRID_KEYS)
    for key in ("family", "speeds_kmh"):
        if key not in grid:
            raise InputError(f"{path}: {where}: missing {key}")
    family = _family(path, where, grid["family"], None)
    speeds = grid["speeds_kmh"]
    if not isinstance(speeds, list) or not speeds:
        raise InputError(f"{path}: {where}: speeds_kmh must be a non-empty list of km/h")
    speeds = [_speed(path, where, "speeds_kmh", s) for s in speeds]
    if "scenario" in grid:
        folder = _scenario_folder(path, where, grid)
        roads: list[tuple[str, RoadSpec | None, str | None]] = [(Path(folder).name, None, folder)]
    else:
        approaches = grid.get("approach_m")
        if not isinstance(approaches, list) or not approaches:
            raise InputError(f"{path}: {where}: give approach_m (a list of m) or scenario (a folder)")
        roads = []
        for approach in approaches:
            road = _road(path, where, grid, approach)
            roads.append((f"a{road.approach:g}", road, None))
    cases = []
    for label, road, folder in roads:
        for v0 in speeds:
            case_id = f"{family}-{label}-v{v0 / KMH:g}"
            cases.append(EvalCase(case_id, family, v0, _seed(seed, case_id), road, folder))
    return cases


def _single_case(path: Path, where: str, table: Mapping[str, Any], seed: int, number: int) -> EvalCase:
    _check_keys(path, where, table, _CASE_KEYS)
    if "speed_kmh" not in table:
        raise InputError(f"{path}: {where}: missing speed_kmh")
    family = _family(path, where, table.get("family"), "custom")
    v0 = _speed(path, where, "speed_kmh", table["speed_kmh"])
    case_id = table.get("id", f"{family}-case{number}")
    if not isinstance(case_id, str) or not case_id or any(c.isspace() for c in case_id):
        raise InputError(f"{path}: {where}: id must be a word without spaces, got {case_id!r}")
    if "scenario" in table:
        return EvalCase(
            case_id, family, v0, _seed(seed, case_id), None, _scenario_folder(path, where, table)
        )
    if "approach_m" not in table:
        raise InputError(f"{path}: {where}: give approach_m (m) or scenario (a folder)")
    road = _road(path, where, table, table["approach_m"])
    return EvalCase(case_id, family, v0, _seed(seed, case_id), road, None)


# -- runs, scenarios, policies -------------------------------------------------------------------


def load_run(folder: str | Path) -> Run:
    """A run folder and its config (`config.toml`, or the defaults when the run has none)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: no such run folder")
    config_path = folder / "config.toml"
    config = load_config(config_path) if config_path.is_file() else defaults()
    return Run(folder, config)


def prepare_scenarios(run: Run, cases: Sequence[EvalCase]) -> tuple[list[EvalCase], dict[str, str]]:
    """Build (once, cached in the run) every road the cases need; cases with their scenario folders.

    Returns the cases and, by case id, the error of a road that could not be built (such a case is
    recorded as failed; the others run).
    """
    vehicle = Scenario.load(run.scenario).vehicle  # the training road's car drives every road
    built: dict[str, str] = {}
    failed: dict[str, str] = {}
    errors: dict[str, str] = {}
    prepared = []
    for case in cases:
        if case.road is None:
            prepared.append(case)
            continue
        key = case.road.key(vehicle)
        if key not in built and key not in failed:
            try:
                built[key] = str(_cached_scenario(run.path(SCENARIO_CACHE) / key, case.road, vehicle))
            except (ScenarioError, OSError) as error:
                failed[key] = f"{type(error).__name__}: {error}"
        if key in failed:
            errors[case.case_id] = failed[key]
        prepared.append(replace(case, scenario=built.get(key)))
    return prepared, errors


def _cached_scenario(folder: Path, road: RoadSpec, vehicle: VehicleParams) -> Path:
    """The road's folder in the cache, built with `build_scenario` unless a loadable one is there."""
    from sumo_net.build import build_scenario

    if folder.is_dir():
        try:
            Scenario.load(folder)
            return folder
        except ScenarioError:
            pass  # a damaged cache entry: build it again
    build_scenario(folder, road.layout(vehicle), force=True)
    write_json(folder / "parameters.json", {"road": asdict(road), "vehicle": vehicle.as_dict()})
    return folder


@dataclass(frozen=True)
class PolicySpec:
    """A policy to evaluate: its name, what `--policy` takes to name it again, and how it acts."""

    name: str
    argument: str
    policy: Policy | None = None
    """The deterministic policy (None for `sumo`)."""
    preset: dict[str, str] | None = None
    """`sumo`'s driver attributes (the style preset without draws); None for learned policies."""
    source: str = ""
    """Where it came from: a file, or the scenario's style preset."""


def resolve_policies(run: Run, names: Sequence[str] | None) -> tuple[list[PolicySpec], list[str]]:
    """The policies to evaluate, and notes on the built-in ones the run lacks.

    `names` None: `sumo` and every trained policy the run holds (the others are noted as absent). Given
    names must exist: an unknown name or a missing artifact is an InputError.
    """
    files = policy_files(run)
    notes = []
    if names is None:
        names = [n for n in BUILTIN_POLICIES if n == "sumo" or n in files]
        notes = [
            f"{n}: absent (no {_artifact(run, n)})"
            for n in BUILTIN_POLICIES
            if n != "sumo" and n not in files
        ]
    specs = []
    for name in dict.fromkeys(names):
        spec = resolve_policy(run, name)
        if spec.name in {s.name for s in specs}:
            raise InputError(f"two policies are both named {spec.name!r}: rename one file")
        specs.append(spec)
    if not specs:
        raise InputError("no policies to evaluate")
    return specs, notes


def _artifact(run: Run, name: str) -> Path:
    from apprentice.pipeline import DDPG_POLICY, REINFORCE_POLICY

    relative = {"expert": "expert_policy.npz", "reinforce": REINFORCE_POLICY, "ddpg": DDPG_POLICY}[name]
    return run.path(relative)


def resolve_policy(run: Run, name: str) -> PolicySpec:
    """One policy by name (`sumo`, `expert`, `reinforce`, `ddpg`) or by file (.npz / .pt)."""
    from agent.policies import load_policy

    if name == "sumo":
        scenario = Scenario.load(run.scenario)
        style = str(run.config["demos"]["style"])
        return PolicySpec(name, name, preset=style_preset(scenario, style), source=f"style_{style}")
    if name in BUILTIN_POLICIES:
        path = _artifact(run, name)
        if not path.is_file():
            raise InputError(
                f"{run.folder}: policy {name!r} needs {path}, which is absent (train it first)"
            )
        return PolicySpec(name, name, policy=load_policy(path), source=str(path))
    path = Path(name)
    if path.suffix in (".npz", ".pt"):
        if not path.is_file():
            raise InputError(f"{path}: no such policy file")
        return PolicySpec(path.stem, name, policy=load_policy(path), source=str(path))
    raise InputError(
        f"unknown policy {name!r} (choose from {', '.join(BUILTIN_POLICIES)}, or give a .npz/.pt file)"
    )


def style_preset(scenario: Scenario, style: str) -> dict[str, str]:
    """A style's own vType attributes (`style_<name>` in the route file), without its draws."""
    from irl.demos.sumo_drivers import styles

    presets = styles(scenario)
    if style not in presets:
        raise InputError(
            f"{scenario.route_files[0]}: no style {style!r} (vTypes style_<name>: "
            f"{', '.join(sorted(presets)) or 'none'})"
        )
    return {k: v for k, v in presets[style].items() if k != "id"}


def reference_driver(scenario: Scenario, preset: Mapping[str, str]) -> dict[str, str]:
    """SUMO's driver for `scenario`: the scenario's car (the ego's vType) driven with `preset`.

    `irl.demos.sumo_drivers.draw_driver` without the draws: the reference policy is the preset itself.
    """
    from irl.demos.sumo_drivers import EGO_ATTRIBUTES

    ego = scenario.vtypes[scenario.ego_type]
    return {**{k: ego[k] for k in EGO_ATTRIBUTES if k in ego}, **preset}


def run_reward(run: Run) -> Reward | None:
    """The recovered reward (girl.json), or None when the run has no GIRL result yet."""
    path = run.path("girl.json")
    return Reward.from_girl(path) if path.is_file() else None


# -- running cases (in the workers) ----------------------------------------------------------------


@dataclass(frozen=True)
class WorkItem:
    """One episode for a worker: a policy on a case, and the reward to score it with."""

    policy: str
    spec: PolicySpec
    case: EvalCase
    reward: Reward | None
    error: str = ""
    """Set when the case cannot run at all (its road failed to build): recorded, not run."""


@dataclass
class ItemResult:
    """A worker's answer: the metrics record and the visited states (0 rows after an error)."""

    record: dict[str, Any]
    states: np.ndarray = field(default_factory=lambda: np.zeros((0, len(STATE_FIELDS))))
    """(T + 1, len(STATE_FIELDS)) float64."""


@lru_cache(maxsize=64)
def _scenario(folder: str) -> Scenario:
    return Scenario.load(folder)


def drive(env: StopSignEnv, item: WorkItem) -> Trajectory:
    """One whole episode of `item`'s policy on its case (SUMO's driver model for `sumo`)."""
    from irl.demos.sumo_drivers import ExpertEpisode, run_expert_episode

    case = item.case
    if case.scenario is None:
        raise ScenarioError(case.case_id, "no scenario folder")
    episode_case = Case(initial_speed=case.initial_speed, seed=case.seed, scenario=case.scenario)
    if item.spec.preset is not None:
        driver = reference_driver(_scenario(case.scenario), item.spec.preset)
        return run_expert_episode(env, ExpertEpisode(episode_case, item.spec.source, driver))
    return run_episode(env, episode_case, item.spec.policy)


def run_item(env: StopSignEnv, item: WorkItem) -> ItemResult:
    """The worker function: run one item and measure it; a failure becomes an error record.

    Catching every exception here is deliberate: a broken case must not stop the batch, and its
    record says what went wrong.
    """
    case = item.case
    record: dict[str, Any] = {
        "policy": item.policy,
        "case_id": case.case_id,
        "family": case.family,
        "scenario": case.scenario or "",
        "approach_m": case.approach,
        "initial_speed_kmh": case.initial_speed / KMH,
    }
    try:
        if item.error:
            raise RuntimeError(item.error)
        trajectory = drive(env, item)
    except Exception as error:  # recorded in the results: see the docstring
        message = " ".join(f"{type(error).__name__}: {error}".split())
        return ItemResult({**_empty_metrics(), **record, "error": message})
    record["approach_m"] = float(trajectory["d_stop"][0])
    return ItemResult(
        {**record, **trajectory_metrics(trajectory, item.reward), "error": ""}, trajectory.states
    )


def _empty_metrics() -> dict[str, Any]:
    return {name: math.nan for name in METRIC_COLUMNS} | {
        "outcome": "error",
        "steps": 0,
        **dict.fromkeys(("success", "stopped_in_window", "speed_ok", "comfort_ok"), False),
    }


def trajectory_metrics(trajectory: Trajectory, reward: Reward | None) -> dict[str, Any]:
    """The per-episode metrics of metrics.csv (SI units; shares as fractions), `success` with its parts.

    Settling is `sumo_net.success`'s: from the first state at or below the limit on. Row k's `a` is the
    acceleration applied during the step before it, so jerk and time over 0.5 g use rows 1 … T.
    """
    verdict = success(trajectory)
    t, v, a, v_lim = (trajectory[name] for name in ("t", "v", "a", "v_lim"))
    dt = np.diff(t)
    legal = np.flatnonzero(v <= v_lim)
    settled = slice(legal[0], None) if legal.size else slice(None)
    excess = np.maximum(0.0, v[settled] / v_lim[settled] - 1.0)
    stopped = trajectory.outcome == "stopped"
    starts_above = v[0] > v_lim[0]
    if reward is not None:
        feature_returns = reward.feature_returns(trajectory, EVAL_GAMMA)
        total = float(feature_returns @ reward.weights)
    else:
        feature_returns, total = np.full(len(FEATURE_NAMES), math.nan), math.nan
    return {
        "outcome": trajectory.outcome,
        "steps": len(trajectory),
        "stop_distance_m": trajectory.d_final,
        "time_to_stop_s": float(t[-1] - t[0]) if stopped else math.nan,
        "settle_time_s": verdict.settle_time if starts_above else math.nan,
        "peak_overspeed": verdict.overspeed,
        "mean_overspeed": float(np.mean(excess)),
        "time_over_limit_share": float(np.mean(v[:-1] > v_lim[:-1])) if len(dt) else 0.0,
        "cruise_ratio": float(np.quantile(v[settled] / v_lim[settled], CRUISE_QUANTILE)),
        "peak_braking_ms2": max(0.0, -float(np.min(a))),
        "peak_abs_a_ms2": verdict.peak_abs_acceleration,
        "peak_jerk_ms3": float(np.max(np.abs(np.diff(a)) / dt)) if len(dt) else 0.0,
        "time_over_half_g_s": float(np.sum(dt[np.abs(a[1:]) > HALF_G])),
        "return": total,
        **{f"return_{n}": float(x) for n, x in zip(FEATURE_NAMES, feature_returns, strict=True)},
        "success": verdict.success,
        "stopped_in_window": verdict.stopped_in_window,
        "speed_ok": verdict.speed_ok,
        "comfort_ok": verdict.comfort_ok,
    }


# -- the evaluation --------------------------------------------------------------------------------


@dataclass
class Evaluation:
    """The tables `evaluate` wrote, and how long it took (s)."""

    metrics: pd.DataFrame
    summary: pd.DataFrame
    style: pd.DataFrame
    wall_s: float
    episodes_s: float
    """Of `wall_s`, the episodes on the workers (the part that parallel workers divide)."""


def demo_cases(run: Run) -> tuple[list[EvalCase], list[Trajectory]]:
    """The style comparison's cases: up to `STYLE_CASES` good demonstrations, spread over their starts.

    Returns the cases (the demonstrations' starts and seeds on their road) and the demonstrations'
    own trajectories (to be measured by `trajectory_metrics` like every policy). Empty without
    demos.csv.
    """
    from irl.demos.dataset import DemoSet, episode_trajectory
    from sumo_net.dynamics import Dynamics

    path = run.path("demos.csv")
    if not path.is_file():
        return [], []
    demos = DemoSet.load(path)
    table = demos.episode_table()
    good = table[table["label"] == "good"].sort_values(["initial_speed", "episode"])
    if good.empty:
        return [], []
    chosen = good.iloc[np.unique(np.linspace(0, len(good) - 1, min(STYLE_CASES, len(good))).round())]
    scenario = demos.meta.get("scenario", "")
    scenario = scenario if scenario and Path(scenario).is_dir() else run.scenario
    dynamics = (
        Dynamics(VehicleParams(**demos.meta["vehicle"])) if "vehicle" in demos.meta else Dynamics()
    )
    rows = demos.rows.groupby("episode")
    cases, trajectories = [], []
    for episode, v0, seed in chosen[["episode", "initial_speed", "seed"]].itertuples(index=False):
        case = EvalCase(f"demo-{episode}", "demos", float(v0), int(seed), None, str(scenario))
        trajectory = episode_trajectory(rows.get_group(episode), dynamics, demos.step_length)
        cases.append(case)
        trajectories.append(trajectory)
    return cases, trajectories


def evaluate(
    run: Run,
    batch: Batch,
    policies: Sequence[PolicySpec],
    out: str | Path,
    workers: int,
) -> Evaluation:
    """Run every policy on every case (and on the demonstrations' starts), measure, write the tables.

    evaluation.json, the mark of a complete evaluation, is removed first and written last.
    """
    out = Path(out)
    start = time.perf_counter()
    (out / "evaluation.json").unlink(missing_ok=True)
    reward = run_reward(run)
    with RolloutPool(workers) as pool:  # first: the workers start while the roads are prepared
        cases, build_errors = prepare_scenarios(run, batch.cases)
        style_cases, demo_trajectories = demo_cases(run)
        items = [
            WorkItem(spec.name, spec, case, reward, build_errors.get(case.case_id, ""))
            for spec in policies
            for case in cases
        ]
        items += [WorkItem(spec.name, spec, case, reward) for spec in policies for case in style_cases]
        sumo = resolve_policy(run, "sumo")
        reference = EvalCase(REFERENCE_CASE, "reference", REFERENCE_SPEED, 0, None, run.scenario)
        items.append(WorkItem("sumo", sumo, reference, reward))
        episodes_start = time.perf_counter()
        results = pool.map(run_item, items, progress="evaluate")
        episodes_s = time.perf_counter() - episodes_start
    batch_results = results[: len(policies) * len(cases)]
    style_results = results[len(batch_results) : -1]

    metrics = _table([r.record for r in batch_results])
    summary = summarize(metrics)
    demo_records = []
    for case, trajectory in zip(style_cases, demo_trajectories, strict=True):
        record = {"policy": DEMOS_NAME, "case_id": case.case_id, "family": "demos"}
        record |= {"scenario": case.scenario, "approach_m": float(trajectory["d_stop"][0])}
        record |= {"initial_speed_kmh": case.initial_speed / KMH, "error": ""}
        demo_records.append(record | trajectory_metrics(trajectory, reward))
    style_cases_table = _table(demo_records + [r.record for r in style_results])
    style = style_summary(style_cases_table)

    write_csv(out / "metrics.csv", metrics)
    _write_parquet(out / "metrics.parquet", metrics)
    write_csv(out / "summary.csv", summary)
    write_csv(out / "style_cases.csv", style_cases_table)
    write_csv(out / "style.csv", style)
    for spec in policies:
        chosen = [r for r in batch_results if r.record["policy"] == spec.name]
        save_trajectories(out / "trajectories" / f"{spec.name}.npz", chosen)
    save_trajectories(out / "trajectories" / "reference.npz", results[-1:])
    wall_s = time.perf_counter() - start
    write_json(
        out / "evaluation.json",
        {
            "run": str(run.folder),
            "batch": str(batch.path),
            "batch_name": batch.name,
            "policies": [{"name": s.name, "argument": s.argument, "source": s.source} for s in policies],
            "cases": len(cases),
            "style_cases": len(style_cases),
            "workers": workers,
            "gamma": EVAL_GAMMA,
            "reward": str(run.path("girl.json")) if reward is not None else None,
            "reference": {"case": REFERENCE_CASE, "scenario": run.scenario, "speed_kmh": 60.0},
            "wall_s": wall_s,
            "episodes_s": episodes_s,
        },
    )
    return Evaluation(metrics, summary, style, wall_s, episodes_s)


def _table(records: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    return pd.DataFrame.from_records(list(records), columns=list(METRIC_COLUMNS))


def _write_parquet(path: Path, table: pd.DataFrame) -> None:
    """metrics.parquet beside the CSV when pyarrow is importable (atomically, like every result)."""
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return
    atomic_write(path, lambda f: table.to_parquet(f, index=False), binary=True)


def load_metrics(path: str | Path) -> pd.DataFrame:
    """A metrics-like CSV back as written: empty errors as "", booleans as booleans."""
    text_columns = ("policy", "case_id", "family", "scenario", "outcome", "error")
    table = pd.read_csv(path, dtype=dict.fromkeys(text_columns, str))
    table["error"] = table["error"].fillna("").astype(str)
    table["scenario"] = table["scenario"].fillna("").astype(str)
    for column in ("success", "stopped_in_window", "speed_ok", "comfort_ok"):
        table[column] = table[column].astype(str).str.lower() == "true"
    return table


def stop_error(stop_distance: pd.Series) -> pd.Series:
    """How far (m) each stop lies outside the success window [0, 5] m (0 inside; NaN for errors)."""
    low, high = STOP_WINDOW
    return np.maximum(low - stop_distance, 0.0) + np.maximum(stop_distance - high, 0.0)


def family_order(families: Sequence[str]) -> list[str]:
    """The distinct families, `seen` and `unseen` first, the others in the order they come."""
    distinct = list(dict.fromkeys(families))
    return sorted(distinct, key=lambda f: ({"seen": 0, "unseen": 1}.get(f, 2), distinct.index(f)))


def summarize(metrics: pd.DataFrame) -> pd.DataFrame:
    """Per policy and family (and `all`): success rate, means and worst cases, errors counted apart."""
    rows = []
    families = [*family_order(metrics["family"]), "all"]
    for policy in dict.fromkeys(metrics["policy"]):
        mine = metrics[metrics["policy"] == policy]
        for family in families:
            group = mine if family == "all" else mine[mine["family"] == family]
            if group.empty:
                continue
            ran = group[group["error"] == ""]
            errors = stop_error(ran["stop_distance_m"])
            worst = ran["stop_distance_m"].iloc[int(np.argmax(errors))] if len(ran) else math.nan
            rows.append(
                {
                    "policy": policy,
                    "family": family,
                    "cases": len(group),
                    "errors": len(group) - len(ran),
                    "success_rate": float(group["success"].mean()),
                    "stopped_in_window_rate": float(group["stopped_in_window"].mean()),
                    "speed_ok_rate": float(group["speed_ok"].mean()),
                    "comfort_ok_rate": float(group["comfort_ok"].mean()),
                    "ran_stop": int((ran["outcome"] == "ran_stop").sum()),
                    "stop_distance_mean_m": ran["stop_distance_m"].mean(),
                    "stop_distance_worst_m": worst,
                    "time_to_stop_mean_s": ran["time_to_stop_s"].mean(),
                    "settle_time_max_s": ran["settle_time_s"].max(),
                    "peak_overspeed_mean": ran["peak_overspeed"].mean(),
                    "peak_overspeed_max": ran["peak_overspeed"].max(),
                    "peak_abs_a_mean_ms2": ran["peak_abs_a_ms2"].mean(),
                    "peak_abs_a_max_ms2": ran["peak_abs_a_ms2"].max(),
                    "peak_jerk_max_ms3": ran["peak_jerk_ms3"].max(),
                    "time_over_half_g_max_s": ran["time_over_half_g_s"].max(),
                    "return_mean": ran["return"].mean(),
                    "return_min": ran["return"].min(),
                }
            )
    return pd.DataFrame.from_records(rows)


STYLE_METRICS = {
    "cruise_ratio": "cruise speed / limit",
    "peak_braking_ms2": "peak braking (m/s²)",
    "stop_distance_m": "stop distance (m)",
    "time_to_stop_s": "time to stop (s)",
}
"""The style comparison's metrics and their labels."""


def style_summary(style_cases: pd.DataFrame) -> pd.DataFrame:
    """Per driver (the demonstrations first): mean and standard deviation of each style metric."""
    columns = ["policy", "cases", "success_rate"]
    columns += [f"{metric}_{stat}" for metric in STYLE_METRICS for stat in ("mean", "std")]
    rows = []
    for policy in dict.fromkeys(style_cases["policy"]):
        group = style_cases[(style_cases["policy"] == policy) & (style_cases["error"] == "")]
        row: dict[str, Any] = {
            "policy": policy,
            "cases": len(group),
            "success_rate": group["success"].mean(),
        }
        for metric in STYLE_METRICS:
            row[f"{metric}_mean"] = group[metric].mean()
            row[f"{metric}_std"] = group[metric].std(ddof=0)
        rows.append(row)
    return pd.DataFrame.from_records(rows, columns=columns)


# -- trajectories ----------------------------------------------------------------------------------


def save_trajectories(path: Path, results: Sequence[ItemResult]) -> None:
    """The states of several episodes in one .npz (atomically): `states` (N, 7) stacked,
    `offsets` (n + 1,) so that episode i is states[offsets[i]:offsets[i + 1]], and `case_ids` (n,)."""
    states = [r.states for r in results]
    offsets = np.concatenate([[0], np.cumsum([len(s) for s in states])]).astype(np.int64)
    stacked = np.concatenate(states) if states else np.zeros((0, len(STATE_FIELDS)))
    arrays = {
        "states": stacked,
        "offsets": offsets,
        "case_ids": np.array([r.record["case_id"] for r in results], dtype=str),
        "fields": np.array(STATE_FIELDS),
    }
    atomic_write(path, lambda f: np.savez_compressed(f, **arrays), binary=True)


def load_trajectories(path: str | Path) -> dict[str, np.ndarray]:
    """case id → its states (T + 1, 7), from a `save_trajectories` file (stateless episodes left out)."""
    with np.load(path, allow_pickle=False) as data:
        offsets, states = data["offsets"], data["states"]
        return {
            str(case_id): states[offsets[i] : offsets[i + 1]]
            for i, case_id in enumerate(data["case_ids"])
            if offsets[i + 1] > offsets[i]
        }


# -- replay ----------------------------------------------------------------------------------------


class FcdRecorder:
    """A live env that also records, after reset and each step, where SUMO has the ego (for FCD).

    Everything else is the env's own (`__getattr__`), so `run_episode` and `run_expert_episode` drive
    it unchanged.
    """

    def __init__(self, env: StopSignEnv) -> None:
        self.env = env
        self.rows: list[dict[str, str]] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def reset(self, **kwargs: Any):
        self.rows = []
        result = self.env.reset(**kwargs)
        self._record()
        return result

    def step(self, action):
        result = self.env.step(action)
        self._record()
        return result

    def _record(self) -> None:
        import libsumo

        vehicle = libsumo.vehicle
        x, y = vehicle.getPosition(EGO_ID)
        self.rows.append(
            {
                "time": f"{libsumo.simulation.getTime():.2f}",
                "id": EGO_ID,
                "x": f"{x:.2f}",
                "y": f"{y:.2f}",
                "angle": f"{vehicle.getAngle(EGO_ID):.2f}",
                "type": vehicle.getTypeID(EGO_ID),
                "pos": f"{vehicle.getLanePosition(EGO_ID):.2f}",
                "lane": vehicle.getLaneID(EGO_ID),
                "slope": f"{vehicle.getSlope(EGO_ID):.2f}",
            }
        )


def replay(item: WorkItem, step_length: float = 0.1) -> tuple[Trajectory, list[dict[str, str]]]:
    """Run one item in this process; its trajectory and the FCD rows, one per state.

    The FCD speed is the trajectory's (the state the policy saw); position, angle and lane are SUMO's.
    """
    env = StopSignEnv(step_length=step_length)
    try:
        recorder = FcdRecorder(env)
        trajectory = drive(recorder, item)  # type: ignore[arg-type]  # an env by duck typing
    finally:
        env.close()
    rows = recorder.rows
    for row, v in zip(rows, trajectory["v"], strict=True):
        row["speed"] = f"{v:.2f}"
    return trajectory, rows


def write_fcd(path: str | Path, rows: Sequence[Mapping[str, str]]) -> Path:
    """SUMO's FCD format: `<fcd-export><timestep time=..><vehicle id= x= y= speed= pos= lane=/>`."""
    root = ET.Element("fcd-export")
    for row in rows:
        timestep = ET.SubElement(root, "timestep", time=row["time"])
        order = ("id", "x", "y", "angle", "type", "speed", "pos", "lane", "slope")
        ET.SubElement(timestep, "vehicle", {key: row[key] for key in order})
    ET.indent(root)

    def write(f) -> None:
        f.write('<?xml version="1.0" encoding="UTF-8"?>\n')
        ET.ElementTree(root).write(f, encoding="unicode")
        f.write("\n")

    return atomic_write(path, write)
