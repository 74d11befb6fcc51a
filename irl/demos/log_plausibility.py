"""Is an imported log a car on this road? Checks for logs that parse but cannot be what they claim.

`irl.demos.log_import` reads a log and refuses what is malformed; a log can still be well formed and
wrong: speeds in km/h read as m/s (a 50 km/h approach becomes 180 km/h), speeds that do not fit the
distances, an hour missing in the middle, a road longer than the scenario's. `problems` finds these,
one line each naming the file, the CSV line, the column and the episode; the import warns with them,
or refuses the log under `--strict`. The tolerances:

- speed against distance: the speed integrated over an episode (trapezoids over the log's samples, m)
  against the distance it drove (the fall of d_stop, m), both over the steps that are not gaps. A
  speedometer may read up to 10 % + 4 km/h over the true speed and never under (UN ECE Regulation
  39); we allow 10 % under as well, for speeds measured otherwise (GPS, wheel sensors), and
  `DISTANCE_ERROR` on each end of the distance. km/h read as m/s is 3.6× off, far outside.
- speed unit: the log's speeds miss the distances but fit them in the other unit within the
  speedometer's 10 %, or (read as m/s) exceed what the vehicle can reach: its top speed, with the
  speedometer's allowance.
- time gaps: a step over `GAP_STEPS` of the log's median steps and over the set's step: the import
  interpolates straight across it, inventing the whole stretch.
- road length: d_stop beyond the scenario's road (the stop line's distance from the route's start), by
  more than `DISTANCE_ERROR`: the log drove another road, and its limits would be read off the wrong one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from sumo_net.ranges import KMH
from sumo_net.scenario import Scenario

if TYPE_CHECKING:
    from irl.demos.log_import import _Log

SPEEDOMETER_OVER = (1.10, 4.0 * KMH)
"""(factor, m/s): a speedometer reads at most factor × the true speed + this (UN ECE R39: 10 %
+ 4 km/h)."""

DISTANCE_ERROR = 5.0
"""How far (m) a logged d_stop may be off at either end of an episode: a GPS fix's or a map match's
few metres."""

GAP_STEPS = 10
"""A time step over this many of the log's median steps is a gap: 9 or more samples missing in a row."""


def problems(
    log: _Log, scenario: Scenario, step_length: float, speed_unit: str, units: Mapping[str, float]
) -> list[str]:
    """Every implausibility of `log` on `scenario` (read with `speed_unit`, one of `units`: unit → factor
    to m/s), one line each; a unit that looks wrong stands for the speed checks it would fail."""
    episodes = log.episodes()
    steps = np.concatenate([np.diff(log.values["time"][rows]) for rows in episodes])
    gap_limit = max(GAP_STEPS * float(np.median(steps)), step_length)
    wrong_unit = _unit_problem(log, episodes, scenario, gap_limit, (speed_unit, units))
    found = [] if wrong_unit is None else [wrong_unit]
    for rows in episodes:
        if wrong_unit is None:
            found += _speed_problems(log, rows, scenario, gap_limit)
        found += _gap_problems(log, rows, gap_limit)
        found += _road_problems(log, rows, scenario)
    return found


def top_speed(scenario: Scenario) -> float:
    """The highest speed (m/s) a log of the scenario's vehicle may show: its top speed as a
    speedometer may read it."""
    factor, offset = SPEEDOMETER_OVER
    return factor * scenario.vehicle.max_speed + offset


def driven(log: _Log, rows: np.ndarray, gap_limit: float) -> tuple[float, float, float]:
    """(integrated speed m, fall of d_stop m, duration s) of one episode's log rows, over its steps
    up to `gap_limit` (s) long: across a gap neither says what the car did."""
    t, v, d = (log.values[key][rows] for key in ("time", "speed", "d_stop"))
    dt = np.diff(t)
    kept = dt <= gap_limit
    speed = np.sum((dt * (v[1:] + v[:-1]) / 2.0)[kept])
    return float(speed), float(np.sum(-np.diff(d)[kept])), float(np.sum(dt[kept]))


def agrees(speed_m: float, distance_m: float, duration_s: float) -> bool:
    """Whether an integrated speed (m) fits a distance driven (m) over `duration_s` within the
    tolerances of the module docstring."""
    factor, offset = SPEEDOMETER_OVER
    low = (distance_m - 2.0 * DISTANCE_ERROR) / factor
    high = factor * (distance_m + 2.0 * DISTANCE_ERROR) + offset * duration_s
    return low <= speed_m <= high


def _unit_problem(
    log: _Log,
    episodes: list[np.ndarray],
    scenario: Scenario,
    gap_limit: float,
    unit: tuple[str, Mapping[str, float]],
) -> str | None:
    """The line saying the speeds look like another unit, or None: over the whole log, they miss the
    distances but match them in the other unit within the speedometer's factor (a km/h log read as
    m/s is 3.6× off; one 3× off is not taken for it), or they exceed the vehicle's top speed only in
    this unit. `unit`: the log's speed unit and `problems`'s `units`."""
    speed_unit, units = unit
    other = next(name for name in units if name != speed_unit)
    convert = units[other] / units[speed_unit]
    speed, distance, duration = np.sum([driven(log, rows, gap_limit) for rows in episodes], axis=0)
    factor = SPEEDOMETER_OVER[0]
    top = top_speed(scenario)
    fastest = int(np.argmax(log.values["speed"]))
    v = float(log.values["speed"][fastest])
    ratio = speed / distance if distance > 0.0 else math.inf
    if not agrees(speed, distance, duration) and abs(math.log(ratio * convert)) <= math.log(factor):
        why = f"they integrate to {ratio:.2f}× the distance driven"
    elif v > top and v * convert <= top:
        why = f"they reach {v:.1f} m/s, over the vehicle's top speed ({top:.1f} m/s on a speedometer)"
    else:
        return None
    problem = f"the speeds look like {other}, not {speed_unit} ({why}): give --speed-unit {other}"
    return str(log.fail(fastest, "speed", problem))


def _speed_problems(log: _Log, rows: np.ndarray, scenario: Scenario, gap_limit: float) -> list[str]:
    """The episode's speeds against its distance (gaps left out), and against the top speed."""
    found = []
    speed, distance, duration = driven(log, rows, gap_limit)
    if not agrees(speed, distance, duration):
        found.append(str(log.fail(int(rows[0]), "speed", (
            f"{log.where(rows[0])}speeds integrate to {speed:.1f} m over {duration:.1f} s, but d_stop "
            f"falls by {distance:.1f} m: further apart than a speedometer's 10 % + 4 km/h allows"
        ))))  # fmt: skip
    top = top_speed(scenario)
    over = np.flatnonzero(log.values["speed"][rows] > top)
    if over.size:
        row = int(rows[over[0]])
        v = log.values["speed"][row]
        found.append(str(log.fail(row, "speed", (
            f"{log.where(row)}speed {v:.1f} m/s is over the vehicle's top speed ({top:.1f} m/s on "
            "a speedometer)"
        ))))  # fmt: skip
    return found


def _gap_problems(log: _Log, rows: np.ndarray, gap_limit: float) -> list[str]:
    """The episode's longest time gap over `gap_limit` (s), with how many there are."""
    t = log.values["time"][rows]
    steps = np.diff(t)
    gaps = np.flatnonzero(steps > gap_limit)
    if not gaps.size:
        return []
    longest = int(gaps[np.argmax(steps[gaps])])
    row = int(rows[longest + 1])
    more = f" (and {gaps.size - 1} more)" if gaps.size > 1 else ""
    problem = (
        f"{log.where(row)}a gap of {steps[longest]:g} s after time {t[longest]:g} s{more}, over "
        f"{gap_limit:g} s ({GAP_STEPS}× the log's median step): the import interpolates across it"
    )
    return [str(log.fail(row, "time", problem))]


def _road_problems(log: _Log, rows: np.ndarray, scenario: Scenario) -> list[str]:
    """The first d_stop of the episode beyond the scenario's road, by more than `DISTANCE_ERROR`."""
    road = scenario.stop.position
    beyond = np.flatnonzero(log.values["d_stop"][rows] > road + DISTANCE_ERROR)
    if not beyond.size:
        return []
    row = int(rows[beyond[0]])
    problem = (
        f"{log.where(row)}d_stop {log.values['d_stop'][row]:g} m is beyond the road: the scenario's "
        f"stop line is {road:g} m from the start of its route ({scenario.folder})"
    )
    return [str(log.fail(row, "d_stop", problem))]
