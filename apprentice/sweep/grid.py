"""A sweep file (`apprentice sweep SWEEP.toml`): a base config and a grid of config keys, turned into
trials, each with its own config; everything is checked before anything is written.

    [sweep]
    name = "seeds_styles"        # the trials go to runs/<name>/<trial>/
    base = "../shipped.toml"     # the config every trial starts from (relative to this file)
    batch = ""                   # the evaluation batch ("": configs/batches/default.toml)
    parallel = 2                 # trials at once (local: processes; ray: at most this many tasks)
    backend = "local"            # local | ray: where the trials run
    address = ""                 # ray: "" starts Ray here, "auto" or "ray://HOST:10001" a cluster

    [grid]                       # section.key = [values]; every combination is a trial
    "demos.style" = ["normal", "cautious", "aggressive"]
    "*.seed" = [0, 1, 2]         # every section's seed but [scenario]'s (that one picks the roads)
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from apprentice.config import config_from_dict, config_keys, section_types
from sumo_net.errors import InputError, check_known_keys
from sumo_net.files import SAFE_NAME_RULE, is_safe_name, read_toml
from sumo_net.pools import Backend
from sumo_net.ranges import SWEEP_TRIALS, workers_range

SWEEP_KEYS = ("name", "base", "batch", "parallel", "backend", "address")
ALL_SECTIONS = "*"
NOT_IN_ALL = ("scenario",)
"""`*.seed` leaves [scenario] alone: its seed samples the roads, the experiment's condition."""


@dataclass(frozen=True)
class Trial:
    """One grid point: its folder name, the grid's values at it, and its config (TOML's sections)."""

    name: str
    values: dict[str, Any]
    config: dict[str, dict[str, Any]]

    @property
    def fingerprint(self) -> str:
        """A digest of the trial's config: a finished trial whose config changed runs again."""
        return hashlib.sha256(json.dumps(self.config, sort_keys=True).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Sweep:
    path: Path
    name: str
    base: Path
    batch: Path
    parallel: int
    backend: Backend
    grid: dict[str, list[Any]]
    trials: list[Trial]


def load_sweep(path: str | Path) -> Sweep:
    """The sweep file at `path` and its trials, every trial's config checked as `load_config` would."""
    from apprentice.evaluation.batch import DEFAULT_BATCH, load_batch
    from apprentice.pipeline import DEFAULT_CONFIG

    path = Path(path)
    given = read_toml(path, "sweep file")
    check_known_keys(given, ["grid", "sweep"], "section(s)", str(path))
    settings = given.get("sweep", {})
    check_known_keys(settings, SWEEP_KEYS, "key(s) in [sweep]", str(path))
    name = settings.get("name", path.stem)
    parallel = settings.get("parallel", 2)
    if not is_safe_name(name):
        raise InputError(f"{path}: [sweep] name {name!r} must be a plain folder name ({SAFE_NAME_RULE})")
    workers_range(least=1).check(f"{path}: [sweep] parallel", parallel)
    try:
        backend = Backend(settings.get("backend", "local"), settings.get("address", ""))
    except InputError as error:
        raise InputError(f"{path}: [sweep] {error}") from None
    base = _relative(path, settings.get("base", ""), DEFAULT_CONFIG)
    batch = _relative(path, settings.get("batch", ""), DEFAULT_BATCH)
    load_batch(batch)  # every file the sweep names is checked before a trial runs, not at its evaluate
    grid = _check_grid(path, _flat(given.get("grid", {})))
    SWEEP_TRIALS.check(f"{path}: the [grid]'s trials", math.prod(len(v) for v in grid.values()))
    base_config = read_toml(base, "config file")
    trials = [_trial(path, base_config, grid, point) for point in itertools.product(*grid.values())]
    _check_distinct(path, trials)
    return Sweep(path, name, base, batch, parallel, backend, grid, trials)


def _check_distinct(path: Path, trials: list[Trial]) -> None:
    """Refuse grid points that share a trial folder (a value repeated, or values whose `slug` is one:
    "roads/x-y" and "roads/x/y"): the second would overwrite the first's run. Folder names are
    compared case-folded, as a case-insensitive file system would."""
    seen: dict[str, Trial] = {}
    for trial in trials:
        other = seen.setdefault(trial.name.casefold(), trial)
        if other is not trial:
            raise InputError(
                f"{path}: [grid] the values {json.dumps(other.values)} and {json.dumps(trial.values)} "
                f"both make the trial folder {trial.name!r}: give each value once, and values that "
                "differ in more than their punctuation"
            )


def _relative(sweep_path: Path, value: Any, default: Path) -> Path:
    if not isinstance(value, str):
        raise InputError(f"{sweep_path}: [sweep] paths must be strings, got {value!r}")
    return (sweep_path.parent / value) if value else default


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """`{"demos": {"style": [...]}}` (unquoted dotted keys) and `{"demos.style": [...]}` alike."""
    flat = {}
    for key, value in table.items():
        if isinstance(value, dict):
            flat |= _flat(value, f"{prefix}{key}.")
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def _check_grid(path: Path, grid: dict[str, Any]) -> dict[str, list[Any]]:
    """The grid's keys known and each one's values a non-empty list."""
    if not grid:
        raise InputError(f"{path}: the [grid] is empty: give section.key = [values, ...]")
    for key, values in grid.items():
        _target_sections(path, key)
        if not isinstance(values, list) or not values:
            raise InputError(f"{path}: [grid] {key} must be a non-empty list of values")
    return grid


def _target_sections(path: Path, key: str) -> list[str]:
    """The config sections a grid key sets: `section.key`, or every section with the key for `*`."""
    section, _, name = key.partition(".")
    kinds = section_types()
    if section == ALL_SECTIONS:
        targets = [
            s for s, kind in kinds.items()
            if s not in NOT_IN_ALL and name in {f.name for f in fields(kind)}
        ]  # fmt: skip
        if not targets:
            raise InputError(f"{path}: [grid] {key}: no section has a key {name!r}")
        return targets
    if section not in kinds or name not in config_keys(section):
        known = [f"{s}.{k}" for s in kinds for k in config_keys(s)]
        raise InputError(f"{path}: [grid] unknown key {key!r} (known: *.seed, {', '.join(known)})")
    return [section]


def _trial(
    path: Path, base: dict[str, Any], grid: dict[str, list[Any]], point: tuple[Any, ...]
) -> Trial:
    """The trial at one grid point: the base config with the point's values, checked."""
    values = dict(zip(grid, point, strict=True))
    name = "_".join(f"{key.replace(ALL_SECTIONS, 'all')}-{slug(value)}" for key, value in values.items())
    config = {section: dict(table) for section, table in base.items()}
    for key, value in values.items():
        field_name = key.partition(".")[2]
        for section in _target_sections(path, key):
            config.setdefault(section, {})[field_name] = value
    config.setdefault("run", {})["name"] = name
    config_from_dict(config, f"{path}: trial {name}")
    return Trial(name, values, config)


def slug(value: Any) -> str:
    """A grid key or value as part of a folder name (letters, digits, . _ -)."""
    text = json.dumps(value) if not isinstance(value, str) else value
    return re.sub(r"[^A-Za-z0-9._]+", "-", text).strip("-") or "empty"


def toml_text(config: dict[str, dict[str, Any]]) -> str:
    """A config's sections as TOML (plain values: strings, numbers, booleans and lists of them)."""
    lines = []
    for section, table in config.items():
        lines += [f"[{section}]", *(f"{key} = {_toml_value(v)}" for key, v in table.items()), ""]
    return "\n".join(lines)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    return repr(value)
