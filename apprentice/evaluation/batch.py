"""Batch files: the cases of an evaluation, as grids or one by one (`load_batch`).

A case is a scenario (a folder, a road built from parameters: approach length, limits, stop type, or a
road drawn from a road family with its own car) and an initial speed, with its own seed (from the batch
seed and the case id, so the numbers do not depend on the case's place or on the number of workers).
Every start is fair (`sumo_net.trajectory.fair_start`): one the demonstrator can pass from, a faster
one is lowered to it, and a grid's starts that meet there are one case.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from apprentice.config import CONFIGS
from sumo_net.build import RoadLayout
from sumo_net.dynamics import VehicleParams
from sumo_net.env import DEFAULT_SCENARIO
from sumo_net.errors import InputError, check_known_keys
from sumo_net.files import SAFE_NAME_RULE, is_safe_name, read_toml
from sumo_net.ranges import (
    BATCH_CASES,
    KMH,
    LENGTH_M,
    LIMIT_KMH,
    ROADS,
    SEED,
    START_SPEED_KMH,
    Range,
    seed_stream,
)
from sumo_net.scenario import Scenario, ScenarioError
from sumo_net.trajectory import fair_start, fair_start_on

DEFAULT_BATCH = CONFIGS / "batches" / "default.toml"
FAMILY_BATCH = CONFIGS / "batches" / "family.toml"
"""The test of a reward on roads (issue #24): the run's own roads and an unseen family, the batch that
README and docs/evaluation.md evaluate a run on several roads with."""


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
    layout: RoadLayout | None = None
    """A road family's road, with its own car (a `road_family` grid), built by `prepare_scenarios`."""

    @property
    def approach(self) -> float:
        """Nominal distance (m) from the start to the stop line (NaN for a scenario folder)."""
        if self.layout is not None:
            return self.layout.approach
        return self.road.approach if self.road is not None else math.nan


@dataclass(frozen=True)
class Batch:
    """A batch file's cases."""

    path: Path
    name: str
    seed: int
    cases: tuple[EvalCase, ...]
    run_grids: tuple[tuple[str, tuple[float, ...]], ...] = ()
    """(family, starts m/s) of each `run_roads` grid: the run's own roads, added by `on_run_roads`."""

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
_FAMILY_KEYS = ("road_family", "roads", "road_seed")
_GRID_KEYS = ("family", "speeds_kmh", "scenario", "run_roads", *_FAMILY_KEYS, *_ROAD_KEYS)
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
    [[grid]]                  # speeds × roads of a road family, each with its own car
    family = "unseen"
    speeds_kmh = [30, 60, 90]
    road_family = "../families/unseen.toml"   # relative to this file
    roads = 12                # how many roads, drawn with road_seed (`sumo_net.family`)
    road_seed = 1
    [[grid]]                  # speeds × the run's own roads (`on_run_roads`)
    family = "seen"
    speeds_kmh = [30, 60, 90]
    run_roads = true
    [[case]]                  # one case: a built road or a scenario folder (relative to this file)
    id = "my-road-50"         # optional
    speed_kmh = 50
    scenario = "my_roads/hill"    # "" = the shipped road (sumo_net/scenarios/default)
    ```
    """
    path = Path(path)
    data = read_toml(path, "batch file")
    _check_keys(path, "the batch file", data, _TOP_KEYS)
    seed = _value(path, "the batch file", "seed", data.get("seed", 0), SEED)
    name = data.get("name", path.stem)
    if not isinstance(name, str):
        raise InputError(f"{path}: name must be a string, got {name!r}")
    grids, singles = data.get("grid", []), data.get("case", [])
    for key, tables in (("grid", grids), ("case", singles)):
        if not isinstance(tables, list) or not all(isinstance(t, dict) for t in tables):
            raise InputError(f"{path}: {key} must be tables: write [[{key}]]")
    cases: list[EvalCase] = []
    run_grids = []
    for number, grid in enumerate(grids, start=1):
        where = f"[[grid]] #{number}"
        _check_keys(path, where, grid, _GRID_KEYS)
        if "run_roads" in grid:
            run_grids.append(_run_grid(path, where, grid))
        else:
            cases += _grid_cases(path, where, grid, seed, len(cases))
    for number, table in enumerate(singles, start=1):
        cases.append(_single_case(path, f"[[case]] #{number}", table, seed, number))
    if not cases and not run_grids:
        raise InputError(f"{path}: no cases (add [[grid]] or [[case]] tables)")
    if cases:
        _value(path, "the batch file", "its cases", len(cases), BATCH_CASES)
    _check_unique(path, cases)
    return Batch(path, name, seed, tuple(cases), tuple(run_grids))


def _check_unique(path: Path, cases: Sequence[EvalCase]) -> None:
    """InputError naming the first case id that two entries share."""
    seen: set[str] = set()
    for case in cases:
        if case.case_id in seen:
            raise InputError(
                f"{path}: duplicate case id {case.case_id!r} (give the entries other families)"
            )
        seen.add(case.case_id)


def _check_keys(path: Path, where: str, table: Mapping[str, Any], known: Sequence[str]) -> None:
    check_known_keys(table, known, f"key(s) in {where}", str(path))


def _value(path: Path, where: str, key: str, value: Any, allowed: Range) -> Any:
    """`value` if it lies in `allowed` (`sumo_net.ranges`), else an InputError naming the entry."""
    problem = allowed.problem(value)
    if problem:
        raise InputError(f"{path}: {where}: {key}: {problem}")
    return value


def _speed(path: Path, where: str, key: str, value: Any) -> float:
    """An initial speed in km/h, checked, as m/s."""
    return float(_value(path, where, key, value, START_SPEED_KMH)) * KMH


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
    for _, kmh in pairs:
        _value(path, where, "limits", kmh, LIMIT_KMH)
    return tuple((float(p), float(kmh) * KMH) for p, kmh in pairs)


def _road(path: Path, where: str, table: Mapping[str, Any], approach: Any) -> RoadSpec:
    road = RoadSpec(
        approach=float(_value(path, where, "approach_m", approach, LENGTH_M)),
        after=float(_value(path, where, "after_m", table.get("after_m", 100.0), LENGTH_M)),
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
    given = sorted((set(_ROAD_KEYS) | set(_FAMILY_KEYS)) & set(table))
    if given:
        raise InputError(f"{path}: {where}: give scenario or {', '.join(given)}, not both")
    if not isinstance(value, str):
        raise InputError(f"{path}: {where}: scenario must be a folder path, got {value!r}")
    if not value:  # "" is the shipped road, as a config's [scenario] path = "" (an installed wheel too)
        return str(DEFAULT_SCENARIO)
    folder = (path.parent / value).resolve()
    if not folder.exists():
        raise InputError(f"{path}: {where}: scenario {value!r} does not exist ({folder})")
    return str(folder)


def _seed(batch_seed: int, case_id: str) -> int:
    """A case's seed: from the batch seed and its id, so it does not depend on the case's place."""
    return seed_stream(batch_seed, zlib.crc32(case_id.encode())) % 2**31


def _grid_speeds(path: Path, where: str, grid: Mapping[str, Any]) -> tuple[str, list[float]]:
    """A grid's family and its starts (m/s), checked."""
    for key in ("family", "speeds_kmh"):
        if key not in grid:
            raise InputError(f"{path}: {where}: missing {key}")
    family = _family(path, where, grid["family"], None)
    speeds = grid["speeds_kmh"]
    if not isinstance(speeds, list) or not speeds:
        raise InputError(f"{path}: {where}: speeds_kmh must be a non-empty list of km/h")
    return family, [_speed(path, where, "speeds_kmh", s) for s in speeds]


def _run_grid(path: Path, where: str, grid: Mapping[str, Any]) -> tuple[str, tuple[float, ...]]:
    """A `run_roads = true` grid: its family and starts (m/s), for `on_run_roads`."""
    if grid["run_roads"] is not True:
        raise InputError(f"{path}: {where}: run_roads must be true, got {grid['run_roads']!r}")
    given = sorted({"scenario", *_FAMILY_KEYS, *_ROAD_KEYS} & set(grid))
    if given:
        raise InputError(f"{path}: {where}: give run_roads or {', '.join(given)}, not both")
    family, speeds = _grid_speeds(path, where, grid)
    return family, tuple(speeds)


GridRoad = tuple[str, RoadSpec | None, str | None, RoadLayout | None]
"""A grid's road: its label in case ids, and the road spec, scenario folder or family road it is."""


def _grid_roads(path: Path, where: str, grid: Mapping[str, Any]) -> list[GridRoad]:
    """The roads of a grid: one scenario folder, approach lengths × its road keys, or a family's."""
    if "scenario" in grid:
        folder = _scenario_folder(path, where, grid)
        return [(Path(folder).name, None, folder, None)]
    if "road_family" in grid:
        return _family_roads(path, where, grid)
    orphans = sorted({"roads", "road_seed"} & set(grid))
    if orphans:
        raise InputError(f"{path}: {where}: {', '.join(orphans)} need road_family (a family file)")
    approaches = grid.get("approach_m")
    if not isinstance(approaches, list) or not approaches:
        raise InputError(
            f"{path}: {where}: give approach_m (a list of m), scenario (a folder) or road_family"
        )
    roads = [_road(path, where, grid, approach) for approach in approaches]
    return [(f"a{road.approach:g}", road, None, None) for road in roads]


def _family_roads(path: Path, where: str, grid: Mapping[str, Any]) -> list[GridRoad]:
    """`roads` roads of the family file `road_family` (relative to the batch file), drawn with
    `road_seed` as `apprentice scenario sample` draws them; labelled `<family file stem><index>`."""
    from sumo_net.family import FamilySpec

    given = sorted(set(_ROAD_KEYS) & set(grid))
    if given:
        raise InputError(f"{path}: {where}: give road_family or {', '.join(given)}, not both")
    value = grid["road_family"]
    if not isinstance(value, str) or not value:
        raise InputError(f"{path}: {where}: road_family must be a family file, got {value!r}")
    n = _value(path, where, "roads", grid.get("roads", 12), ROADS)
    road_seed = _value(path, where, "road_seed", grid.get("road_seed", 0), SEED)
    spec = FamilySpec.load((path.parent / value).resolve())
    stem = Path(value).stem
    return [
        (f"{stem}{number:02d}", None, None, road.layout)
        for number, road in enumerate(spec.sample(n, road_seed))
    ]


def _fair_speeds(speeds: Sequence[float], road: GridRoad) -> list[float]:
    """A road's starts (m/s), each made fair (`fair_start`) on its limits; starts that meet are one."""
    _, spec, folder, layout = road
    if folder is not None:
        return list(dict.fromkeys(_fair_on_folder(v0, folder) for v0 in speeds))
    limits = (layout or spec).limits
    return list(dict.fromkeys(fair_start(v0, limits) for v0 in speeds))


def _fair_on_folder(v0: float, folder: str) -> float:
    """`fair_start_on` the scenario folder's road; `v0` as it is when the folder does not load (its
    case is then recorded with the error when it runs, and the batch's other cases still run)."""
    try:
        return fair_start_on(v0, Scenario.load(folder))
    except ScenarioError:
        return v0


def _grid_cases(
    path: Path, where: str, grid: Mapping[str, Any], seed: int, before: int
) -> list[EvalCase]:
    """The grid's cases (fair speeds × roads), the `before` cases of the grids above it counted
    against `BATCH_CASES`."""
    family, speeds = _grid_speeds(path, where, grid)
    roads = _grid_roads(path, where, grid)
    _value(path, where, "the batch's cases", before + len(roads) * len(speeds), BATCH_CASES)
    cases = []
    for road in roads:
        label, spec, folder, layout = road
        for v0 in _fair_speeds(speeds, road):
            case_id = _case_id(path, where, f"{family}-{label}-v{v0 / KMH:.4g}")
            cases.append(EvalCase(case_id, family, v0, _seed(seed, case_id), spec, folder, layout))
    return cases


def _case_id(path: Path, where: str, case_id: Any) -> str:
    """A case id, which names the case's files (replays, trajectories): a safe file name."""
    if not is_safe_name(case_id):
        raise InputError(
            f"{path}: {where}: case id {case_id!r} must be a plain file name ({SAFE_NAME_RULE})"
        )
    return case_id


def _single_case(path: Path, where: str, table: Mapping[str, Any], seed: int, number: int) -> EvalCase:
    _check_keys(path, where, table, _CASE_KEYS)
    if "speed_kmh" not in table:
        raise InputError(f"{path}: {where}: missing speed_kmh")
    family = _family(path, where, table.get("family"), "custom")
    v0 = _speed(path, where, "speed_kmh", table["speed_kmh"])
    case_id = _case_id(path, where, table.get("id", f"{family}-case{number}"))
    if "scenario" in table:
        folder = _scenario_folder(path, where, table)
        v0 = _fair_on_folder(v0, folder)
        return EvalCase(case_id, family, v0, _seed(seed, case_id), None, folder)
    if "approach_m" not in table:
        raise InputError(f"{path}: {where}: give approach_m (m) or scenario (a folder)")
    road = _road(path, where, table, table["approach_m"])
    return EvalCase(case_id, family, fair_start(v0, road.limits), _seed(seed, case_id), road, None)


def run_road_cases(
    batch: Batch, roads: Sequence[str], family: str, speeds: Sequence[float]
) -> list[EvalCase]:
    """`family`'s cases on the run's roads (folders): ids `<family>-road<r>-v<km/h>` (r: the run's road
    index), each start made fair on its road (`fair_start`), seeds from the batch seed and the id."""
    cases = []
    for number, folder in enumerate(roads):
        scenario = Scenario.load(folder)
        for v0 in dict.fromkeys(fair_start_on(v, scenario) for v in sorted(speeds)):
            case_id = f"{family}-road{number}-v{v0 / KMH:.4g}"
            cases.append(EvalCase(case_id, family, v0, _seed(batch.seed, case_id), None, str(folder)))
    return cases


def on_run_roads(batch: Batch, roads: Sequence[str]) -> Batch:
    """The batch with its `run_roads` grids on the run's roads (folders), before its other cases."""
    added = [case for family, speeds in batch.run_grids
             for case in run_road_cases(batch, roads, family, speeds)]  # fmt: skip
    _check_unique(batch.path, added + list(batch.cases))
    return Batch(batch.path, batch.name, batch.seed, tuple(added) + batch.cases)


def seen_on_roads(batch: Batch, roads: Sequence[str]) -> Batch:
    """The batch for a run trained on several roads: those roads are the `seen` family (each from the
    speeds of the batch's own seen cases, all its speeds when it has none), and the batch's seen cases,
    on roads the run never drove, count as `unseen` (`run_road_cases`: ids `seen-road<r>-v<km/h>`)."""
    seen = [case for case in batch.cases if case.family == "seen"] or list(batch.cases)
    added = run_road_cases(batch, roads, "seen", {case.initial_speed for case in seen})
    relabelled = [replace(c, family="unseen" if c.family == "seen" else c.family) for c in batch.cases]
    return Batch(batch.path, batch.name, batch.seed, tuple(added + relabelled))
