"""Built scenario folders kept by what they were built from, so that each road is built once.

`build_scenario` runs netconvert until the stop line and the limit changes lie where they were asked
for (a few tenths of a second a road); a family sampled again, or an evaluation batch run again, asks
for the same roads. The cache holds one scenario folder per road, named by `layout_key`: a hash of the
`RoadLayout` and of what builds it (sumo_net/build.py's code and SUMO's version), so a change to
either builds anew. An entry appears whole (`sumo_net.files.write_folder`), is built under the cache's
lock, and is reused while `Scenario.load` accepts it.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import os
import shutil
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

from tqdm import tqdm

from sumo_net import build
from sumo_net.build import BUILD_MARKER, RoadLayout, build_scenario
from sumo_net.files import locked, write_folder, write_json
from sumo_net.scenario import Scenario, ScenarioError

DEFAULT_CACHE = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "apprentice-drive"
DEFAULT_CACHE /= "roads"
"""Where `apprentice scenario sample` and the run config's `[scenario] family` keep built roads."""

LAYOUT_FILE = "layout.json"
"""Written into each entry: the `RoadLayout` it was built from (m, m/s, the vehicle in SI units)."""


@functools.cache
def _builder_version() -> str:
    """Hash of the code that turns a layout into files: build.py and the netconvert of SUMO."""
    code = Path(build.__file__).read_bytes()
    sumo = importlib.metadata.version("eclipse-sumo")
    return hashlib.sha256(code + sumo.encode()).hexdigest()


def layout_key(layout: RoadLayout) -> str:
    """The cache entry's name for `layout`: 16 hex digits of its parameters' and the builder's hash."""
    data = {"layout": asdict(layout), "builder": _builder_version()}
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def _usable(folder: Path) -> bool:
    if not (folder / BUILD_MARKER).is_file():
        return False
    try:
        Scenario.load(folder)
    except ScenarioError:
        return False  # a damaged entry (an edit, a stale net): built again
    return True


def _build_entry(folder: Path, layout: RoadLayout) -> Path:
    def write(staging: Path) -> None:
        build_scenario(staging, layout)
        write_json(staging / LAYOUT_FILE, asdict(layout))

    try:
        write_folder(folder, write, BUILD_MARKER)
    except ScenarioError as error:
        raise ScenarioError(folder, f"{error.problem} (road {json.dumps(asdict(layout))})") from None
    return folder


def _remove_leftovers(cache: Path) -> None:
    """Delete what killed builds left in the cache (hidden staging folders); call it holding the lock."""
    for path in cache.iterdir():
        if path.name.startswith(".") and path.name != ".lock":
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()


def cached_roads(
    cache: str | Path,
    layouts: Sequence[RoadLayout],
    workers: int = 2,
    progress: str | None = None,
) -> list[Path]:
    """Each layout's scenario folder in `cache`, building those not there yet in `workers` threads
    (netconvert runs as a subprocess, so threads build in parallel); `progress` names a tqdm bar."""
    cache = Path(cache)
    cache.mkdir(parents=True, exist_ok=True)
    folders = [cache / layout_key(layout) for layout in layouts]
    with locked(cache, wait=True, what="the road cache"):
        _remove_leftovers(cache)
        missing = {f: layout for f, layout in zip(folders, layouts, strict=True) if not _usable(f)}
        if missing:
            bar = tqdm(total=len(missing), desc=progress, unit="road", disable=progress is None)
            with bar, ThreadPoolExecutor(max(1, min(workers, len(missing)))) as pool:
                for _ in pool.map(_build_entry, missing, missing.values()):
                    bar.update()
    return folders
