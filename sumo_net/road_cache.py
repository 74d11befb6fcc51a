"""Built scenario folders kept by what they were built from, so that each road is built once.

`build_scenario` runs netconvert until the stop line and the limit changes lie where they were asked
for (a few tenths of a second a road); a family sampled again, or an evaluation batch run again, asks
for the same roads. The cache holds one scenario folder per road, named by `layout_key`: a hash of the
`RoadLayout` and of what builds it (sumo_net/build.py's code and SUMO's version), so a change to
either builds anew. An entry appears whole (`sumo_net.files.write_folder`), is built under the cache's
lock, and is reused while `Scenario.load` accepts it and its layout.json is its key's layout. The
clean-up under the lock removes only the staging of killed builds (`sumo_net.files.remove_partials`):
a cache folder may be any folder (`--cache .`), and its other entries are never touched.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import json
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict
from pathlib import Path

from tqdm import tqdm

from sumo_net import build
from sumo_net.build import BUILD_MARKER, RoadLayout, build_scenario
from sumo_net.errors import InputError
from sumo_net.files import locked, remove_partials, write_folder, write_json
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


def _usable(folder: Path, layout: RoadLayout) -> bool:
    """Whether the entry `folder` can be used for `layout`: False when it is missing or damaged (an
    edit, a stale net: built again, as it holds the cache's marks). An entry whose layout.json is not
    `layout` (another road put there by hand) is refused: the key is the layout's hash, so only a
    person made it, and replacing it would delete what the cache did not write."""
    if not (folder / BUILD_MARKER).is_file() or not (folder / LAYOUT_FILE).is_file():
        return False
    try:
        recorded = json.loads((folder / LAYOUT_FILE).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    if recorded != json.loads(json.dumps(asdict(layout), default=float)):
        raise InputError(
            f"{folder / LAYOUT_FILE}: cache entry {folder.name} holds another road than its key's "
            f"(road {json.dumps(asdict(layout))}): delete the entry to build it again"
        )
    try:
        Scenario.load(folder)
    except ScenarioError:
        return False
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
        remove_partials(cache, below=False)  # what killed builds left; nothing else
        missing = {
            f: layout for f, layout in zip(folders, layouts, strict=True) if not _usable(f, layout)
        }
        if missing:
            bar = tqdm(total=len(missing), desc=progress, unit="road", disable=progress is None)
            with bar, ThreadPoolExecutor(max(1, min(workers, len(missing)))) as pool:
                for _ in pool.map(_build_entry, missing, missing.values()):
                    bar.update()
    return folders
