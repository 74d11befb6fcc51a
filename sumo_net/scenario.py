"""Scenarios: folders of plain SUMO files, read into what the environment needs to know about the road.

A scenario folder holds the netconvert sources a person edits (`*.nod.xml`, `*.edg.xml`), the generated
`*.net.xml`, the route file (`*.rou.xml`: the ego's vType, with its vehicle parameters, and its
route) and
a `*.sumocfg` tying them together. `Scenario.load` finds, generically and from the files alone: the ego's
route, the legal limit along it (lane speeds), the first stop-type link on it (state `s`, priority_stop,
or `w`, allway_stop) and the stop line's position along the route (from lane lengths: netconvert's
junction shapes move stop lines away from node positions), the route's length and the episode time limit.
"""

from __future__ import annotations

import hashlib
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import sumolib

from sumo_net.dynamics import VTYPE_ATTRIBUTES, VTYPE_KEYS, VehicleParams
from sumo_net.errors import InputError
from sumo_net.ranges import LENGTH_M, LIMIT_KMH, TIME_LIMIT_S, kmh

EGO_ID = "ego"
"""The id of the ego vehicle in every scenario's route file."""

STOP_LINK_STATES = frozenset({"s", "w"})
"""SUMO link states of a stop: `s` (priority_stop, minor road) and `w` (allway_stop)."""

SOURCE_PATTERNS = ("*.nod.xml", "*.edg.xml", "*.con.xml", "*.typ.xml")
"""The netconvert inputs of a scenario: the files a person edits by hand."""

SOURCE_HASH_FILE = ".net-sources.sha256"
"""Written by `build`: the hash of the sources the net was generated from (staleness check)."""

CRAWL_SPEED = 2.5
"""Speed (m/s) of the slowest legal driver, for the default time limit: route length / this + 30 s."""


class ScenarioError(InputError):
    """A scenario that cannot be used; its message is one line naming the file and the problem."""

    def __init__(self, path: str | Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)
        self.problem = problem

    def __reduce__(self) -> tuple:
        """Pickle by the constructor's arguments (path, problem), which the default (the message alone)
        cannot rebuild: a worker process sends its exception back to the parent by pickle."""
        return (type(self), (self.path, self.problem), self.__dict__)


@dataclass(frozen=True)
class LimitSegment:
    """A stretch of the route with one legal limit: [start, end) in m from the route's start."""

    start: float
    end: float
    speed: float
    """The legal limit (m/s)."""


@dataclass(frozen=True)
class StopLine:
    """The first stop on the ego's route."""

    position: float
    """Distance (m) of the stop line from the route's start (the end of the approach lane)."""
    junction: str
    junction_type: str
    link_state: str
    lane: str
    """The approach lane whose end is the stop line."""


@dataclass(frozen=True)
class Scenario:
    """One road, read from its SUMO files. Build with `Scenario.load`."""

    folder: Path
    sumocfg: Path
    net_file: Path
    route_files: tuple[Path, ...]
    route_edges: tuple[str, ...]
    route_lanes: tuple[tuple[str, float, float], ...]
    """(lane id, start m along the route, length m) of each normal edge's first lane on the route."""
    limits: tuple[LimitSegment, ...]
    stop: StopLine
    route_length: float
    """Length (m) of the ego's route, junction interiors included."""
    time_limit: float
    """Episode time limit (s): the sumocfg's end time, or route length / CRAWL_SPEED + 30 s."""
    vehicle: VehicleParams
    ego_type: str
    """The ego's vType id."""
    vtypes: dict[str, dict[str, str]]
    """Every vType of the route files, id → attributes (the driver-style presets live here)."""
    vtype_params: dict[str, dict[str, str]]
    """Every vType's `<param>` entries, id → key → value."""

    @staticmethod
    def load(path: str | Path) -> Scenario:
        """Read a scenario from its folder or its `.sumocfg`; raise `ScenarioError` if it is unusable."""
        return _load(Path(path))

    def lane_at(self, position: float) -> tuple[str, float]:
        """The route lane at `position` (m along the route, not in a junction) and the offset on it."""
        for lane, start, length in self.route_lanes:
            if start <= position < start + length:
                return lane, position - start
        raise ValueError(f"position {position:.1f} m is not on a lane of the route (junction or beyond)")

    def limit_at(self, position: float) -> float:
        """The legal limit (m/s) at `position` (m along the route)."""
        for segment in self.limits:
            if position < segment.end:
                return segment.speed
        return self.limits[-1].speed

    @cached_property
    def limit_changes(self) -> tuple[tuple[float, float], ...]:
        """(position m, new limit m/s) of every change of limit along the route, in order."""
        return tuple((s.start, s.speed) for s in self.limits[1:])

    def files_hash(self) -> str:
        """sha256 over the scenario's SUMO files (sources, net, routes, config), for provenance."""
        digest = hashlib.sha256()
        for path in sorted({*self.source_files(), self.net_file, *self.route_files, self.sumocfg}):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
        return digest.hexdigest()

    def source_files(self) -> list[Path]:
        """The netconvert sources in the scenario folder."""
        return source_files(self.folder)


def source_files(folder: Path) -> list[Path]:
    """The netconvert sources (`SOURCE_PATTERNS`) in `folder`, sorted."""
    return sorted(p for pattern in SOURCE_PATTERNS for p in folder.glob(pattern))


def sources_hash(folder: Path) -> str:
    """sha256 of the netconvert sources in `folder` (names and contents)."""
    digest = hashlib.sha256()
    for path in source_files(folder):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def find_sumocfg(path: Path) -> Path:
    """The scenario's `.sumocfg`: `path` itself, or the only one in the folder `path`."""
    if path.is_dir():
        configs = sorted(path.glob("*.sumocfg"))
        if len(configs) != 1:
            found = "no .sumocfg" if not configs else f"{len(configs)} .sumocfg files"
            raise ScenarioError(path, f"expected one .sumocfg in the scenario folder, found {found}")
        return configs[0]
    if not path.exists():
        raise ScenarioError(path, "no such file or folder")
    if path.suffix != ".sumocfg":
        raise ScenarioError(path, "not a scenario: give its folder or its .sumocfg")
    return path


def _parse_xml(path: Path) -> ET.Element:
    if not path.is_file():
        raise ScenarioError(path, "missing file")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as error:
        raise ScenarioError(path, f"malformed XML ({error})") from None


def _config_value(root: ET.Element, section: str, key: str) -> str | None:
    node = root.find(f"{section}/{key}")
    return None if node is None else node.get("value")


def _check_fresh(folder: Path, net_file: Path) -> None:
    """Fail when the net was generated from other sources than the ones in the folder."""
    sources = source_files(folder)
    if not sources:
        return
    recorded = folder / SOURCE_HASH_FILE
    if recorded.is_file():
        if recorded.read_text().split()[0] != sources_hash(folder):
            raise ScenarioError(
                net_file,
                "stale net: its sources changed since it was built; "
                f"run `apprentice scenario build --from {folder}`",
            )
        return
    newest = max(sources, key=lambda p: p.stat().st_mtime)
    if newest.stat().st_mtime > net_file.stat().st_mtime + 1.0:
        raise ScenarioError(
            net_file,
            f"stale net: older than {newest.name}; run `apprentice scenario build --from {folder}`",
        )


def _number(path: Path, owner: str, key: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ScenarioError(path, f"{owner} {key}={text!r} is not a number") from None
    if not math.isfinite(value) or value <= 0.0:
        raise ScenarioError(path, f"{owner} {key}={text!r} must be positive")
    return value


def _check_net(path: Path, root: ET.Element) -> None:
    """Fail, naming the lane or connection, on what sumolib would crash on or accept silently: a lane
    speed (m/s) or length (m) that is not a positive number, a lane longer than `LENGTH_M` (its time
    limit would run away), a connection to an edge not in the net."""
    edges = {edge.get("id") for edge in root.iter("edge")}
    for lane in root.iter("lane"):
        owner = f"lane {lane.get('id')!r}"
        _number(path, owner, "speed", lane.get("speed", ""))
        if LENGTH_M.problem(_number(path, owner, "length", lane.get("length", ""))):
            raise ScenarioError(
                path, f"{owner} length={lane.get('length')!r}: a lane must be {LENGTH_M.describe()}"
            )
    for connection in root.iter("connection"):
        for end in ("from", "to"):
            if connection.get(end) not in edges:
                raise ScenarioError(
                    path,
                    f"connection {connection.get('from')!r} → {connection.get('to')!r} uses edge "
                    f"{connection.get(end)!r}, not in this net",
                )


def _read_net(path: Path, root: ET.Element) -> sumolib.net.Net:
    """The net at `path` (with junction interiors), after `_check_net` on its XML `root`; what sumolib
    still refuses, in one line."""
    _check_net(path, root)
    try:
        return sumolib.net.readNet(str(path), withInternal=True)
    except (KeyError, ValueError, AttributeError, IndexError, TypeError) as error:
        raise ScenarioError(
            path, f"sumolib cannot read the net ({type(error).__name__}: {error})"
        ) from None


def _vehicle_params(path: Path, vtype: ET.Element) -> VehicleParams:
    """VehicleParams from the ego's vType: attributes `mass`/`maxSpeed` and `<param>` entries."""
    owner = f"vType {vtype.get('id')!r}"
    params = {p.get("key"): p.get("value", "") for p in vtype.iter("param")}
    values = {}
    for name, key in VTYPE_KEYS.items():
        text = vtype.get(key) if key in VTYPE_ATTRIBUTES else params.get(key)
        if text is not None:
            values[name] = _number(path, owner, key, text)
    return VehicleParams(**values)


def _read_routes(route_files: tuple[Path, ...]) -> tuple[Path, ET.Element, list[str], dict]:
    """The ego's route file, vType element and edge list, and all vTypes by id."""
    vtypes: dict[str, ET.Element] = {}
    routes: dict[str, list[str]] = {}
    ego: tuple[Path, ET.Element] | None = None
    for path in route_files:
        root = _parse_xml(path)
        for vtype in root.iter("vType"):
            vtypes[vtype.get("id", "")] = vtype
        for route in root.iter("route"):
            if route.get("id"):
                routes[route.get("id")] = route.get("edges", "").split()
        for vehicle in root.iter("vehicle"):
            if vehicle.get("id") == EGO_ID:
                ego = (path, vehicle)
    if ego is None:
        names = ", ".join(p.name for p in route_files)
        raise ScenarioError(route_files[0], f"no vehicle with id {EGO_ID!r} in {names}")
    path, vehicle = ego
    inline = vehicle.find("route")
    if inline is not None:
        edges = inline.get("edges", "").split()
    elif vehicle.get("route") in routes:
        edges = routes[vehicle.get("route")]
    else:
        raise ScenarioError(path, f"vehicle {EGO_ID!r} has no route (route={vehicle.get('route')!r})")
    if not edges:
        raise ScenarioError(path, f"the route of vehicle {EGO_ID!r} has no edges")
    type_id = vehicle.get("type", "DEFAULT_VEHTYPE")
    if type_id not in vtypes:
        raise ScenarioError(path, f"vehicle {EGO_ID!r} has type {type_id!r}, which no vType defines")
    return path, vtypes[type_id], edges, vtypes


def _via_length(net: sumolib.net.Net, connection) -> float:
    """Length (m) of the junction interior a connection drives through (its chain of internal lanes)."""
    length = 0.0
    lane_id = connection.getViaLaneID()
    while lane_id:
        lane = net.getLane(lane_id)
        length += lane.getLength()
        following = [c.getToLane() for c in lane.getOutgoing()]
        internal = following and following[0].getEdge().getFunction() == "internal"
        lane_id = following[0].getID() if internal else ""
    return length


def _walk_route(net_path: Path, net: sumolib.net.Net, edges: list[str]):
    """Limit segments, the first stop and the route length, from lane lengths along the route.

    A junction interior takes the limit of the edge it leads into: the sign stands where the next
    road begins, while netconvert gives internal lanes averaged or turn-reduced speeds.
    """
    segments: list[list[float]] = []
    lanes: list[tuple[str, float, float]] = []
    stop: StopLine | None = None
    position = 0.0
    for edge_id in edges:
        if not net.hasEdge(edge_id):
            raise ScenarioError(net_path, f"the ego's route uses edge {edge_id!r}, not in this net")
    for i, edge_id in enumerate(edges):
        edge = net.getEdge(edge_id)
        speed = edge.getLane(0).getSpeed()
        start = position
        position += edge.getLength()
        lanes.append((edge.getLane(0).getID(), start, edge.getLength()))
        if i + 1 < len(edges):
            nxt = net.getEdge(edges[i + 1])
            links = edge.getOutgoing().get(nxt, [])
            if not links:
                raise ScenarioError(
                    net_path, f"the ego's route is broken: no connection {edge_id} → {edges[i + 1]}"
                )
            link = links[0]
            if stop is None and link.getState() in STOP_LINK_STATES:
                junction = link.getJunction()
                stop = StopLine(
                    position=position,
                    junction=junction.getID(),
                    junction_type=junction.getType(),
                    link_state=link.getState(),
                    lane=link.getFromLane().getID(),
                )
            segments.append([start, position, speed])
            interior = _via_length(net, link)
            segments.append([position, position + interior, nxt.getLane(0).getSpeed()])
            position += interior
        else:
            segments.append([start, position, speed])
    if stop is None:
        raise ScenarioError(
            net_path,
            "no stop on the ego's route (no link in state 's' or 'w': a priority_stop "
            "junction with a crossing priority road, or an allway_stop)",
        )
    merged: list[list[float]] = []
    for start, end, speed in segments:
        if end <= start:
            continue
        if merged and abs(merged[-1][2] - speed) < 1e-9:
            merged[-1][1] = end
        else:
            merged.append([start, end, speed])
    limits = tuple(LimitSegment(*segment) for segment in merged)
    return limits, stop, position, tuple(lanes)


def _check_limits(net_file: Path, limits: tuple[LimitSegment, ...]) -> None:
    """Every limit along the route in `LIMIT_KMH`: outside it, the observation's v_lim leaves the
    env's observation space (or no car could drive the road)."""
    for segment in limits:
        if LIMIT_KMH.problem(kmh(segment.speed)):
            raise ScenarioError(
                net_file,
                f"the ego's route has a limit of {kmh(segment.speed):g} km/h from "
                f"{segment.start:.1f} m: a limit must be {LIMIT_KMH.describe()}",
            )


def _time_limit(sumocfg: Path, end: str | None, route_length: float) -> float:
    """The episode time limit (s): the sumocfg's `<time><end>` or route length / CRAWL_SPEED + 30 s,
    in `TIME_LIMIT_S` (a road of 1e9 m gave 4e8 s: an evaluation that never ended)."""
    if end is None:
        time_limit = route_length / CRAWL_SPEED + 30.0
        where = f"the route of {route_length:g} m gives a time limit (at {CRAWL_SPEED:g} m/s) of"
    else:
        time_limit = _number(sumocfg, "<time>", "end", end)
        where = "<time> end ="
    if TIME_LIMIT_S.problem(time_limit):
        raise ScenarioError(sumocfg, f"{where} {time_limit:g} s: must be {TIME_LIMIT_S.describe()}")
    return time_limit


def _load(path: Path) -> Scenario:
    sumocfg = find_sumocfg(path)
    folder = sumocfg.parent
    config = _parse_xml(sumocfg)
    net_name = _config_value(config, "input", "net-file")
    route_names = _config_value(config, "input", "route-files")
    if not net_name:
        raise ScenarioError(sumocfg, "no <input><net-file> in the config")
    if not route_names:
        raise ScenarioError(sumocfg, "no <input><route-files> in the config")
    net_file = folder / net_name
    route_files = tuple(folder / name.strip() for name in route_names.split(",") if name.strip())
    net_root = _parse_xml(net_file)  # a missing or malformed net, before the staleness check
    _check_fresh(folder, net_file)
    route_path, vtype, edges, vtypes = _read_routes(route_files)
    vehicle = _vehicle_params(route_path, vtype)
    net = _read_net(net_file, net_root)
    limits, stop, route_length, lanes = _walk_route(net_file, net, edges)
    _check_limits(net_file, limits)
    time_limit = _time_limit(sumocfg, _config_value(config, "time", "end"), route_length)
    return Scenario(
        folder=folder,
        sumocfg=sumocfg,
        net_file=net_file,
        route_files=route_files,
        route_edges=tuple(edges),
        route_lanes=lanes,
        limits=limits,
        stop=stop,
        route_length=route_length,
        time_limit=time_limit,
        vehicle=vehicle,
        ego_type=vtype.get("id", ""),
        vtypes={k: dict(v.attrib) for k, v in vtypes.items()},
        vtype_params={
            k: {p.get("key", ""): p.get("value", "") for p in v.iter("param")} for k, v in vtypes.items()
        },
    )
