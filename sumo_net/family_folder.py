"""A sampled road family as a folder of plain scenario folders, with a record of what was drawn.

    DIR/family.json    the spec (file, sha256), n, seed, and each road: folder, cache key, parameters
    DIR/family.toml    a copy of the spec file used
    DIR/road-000/ ...  scenario folders: copies of the road cache's entries (`sumo_net.road_cache`),
                       checked, edited and rebuilt like any other (`apprentice scenario build --from`)

The folder is written whole (`sumo_net.files.write_folder`): a failed or killed run leaves the old
folder or none, never part of one.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

from sumo_net.errors import InputError
from sumo_net.family import FamilySpec
from sumo_net.files import check_owned, locked, write_folder, write_json
from sumo_net.road_cache import cached_roads

FAMILY_MARKER = ".apprentice-family"
"""Left in every family folder: `--force` replaces only a folder holding it."""

MANIFEST = "family.json"
SPEC_COPY = "family.toml"


def road_names(n: int) -> list[str]:
    """The roads' folder names, `road-000` on (zero-padded to sort in order)."""
    width = max(3, len(str(n - 1)))
    return [f"road-{i:0{width}d}" for i in range(n)]


def _check_out(out: Path, force: bool) -> None:
    """Refuse, before anything is built, an `out` that `sumo_net.files.check_owned` refuses (not a
    family folder), or a family folder when `force` was not given."""
    check_owned(out, FAMILY_MARKER, "scenario sample")
    if (out / FAMILY_MARKER).is_file() and not force:
        raise InputError(f"{out}: already holds a family (use --force to replace it)")


def write_family(
    spec: FamilySpec,
    n: int,
    seed: int,
    out: str | Path,
    cache: str | Path,
    workers: int = 2,
    force: bool = False,
    progress: str | None = None,
) -> dict[str, Any]:
    """Sample `n` roads of `spec` with `seed`, build them through `cache`, write the folder `out`;
    returns the manifest (`family.json`).

    Holds `out`'s lock throughout (`.NAME.lock` beside it): a second sample into the same folder
    waits, then finds the first one's family (refused without `force`, replaced with it).
    """
    out = Path(out)
    with locked(out, wait=True, what="family folder", beside=True):
        _check_out(out, force)
        return _write(spec, n, seed, out, cache, workers, progress)


def _write(
    spec: FamilySpec, n: int, seed: int, out: Path, cache: str | Path, workers: int, progress: str | None
) -> dict[str, Any]:
    """`write_family`'s work, under its lock."""
    roads = spec.sample(n, seed)
    folders = cached_roads(cache, [road.layout for road in roads], workers, progress)
    names = road_names(n)
    manifest = {
        "spec": str(spec.path),
        "spec_sha256": spec.sha256,
        "n": n,
        "seed": seed,
        "roads": [
            {"folder": name, "cache_key": folder.name, **road.parameters}
            for name, folder, road in zip(names, folders, roads, strict=True)
        ],
    }

    def write(staging: Path) -> None:
        staging.chmod(0o755)  # a staging folder is private (mkdtemp); the family is not
        for name, folder in zip(names, folders, strict=True):
            shutil.copytree(folder, staging / name)
        (staging / SPEC_COPY).write_text(spec.text)
        write_json(staging / MANIFEST, manifest)

    write_folder(out, write, FAMILY_MARKER, "scenario sample")
    return manifest
