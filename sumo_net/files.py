"""Result files written safely: atomically (a temporary file in the same folder, then a rename, so a
crash never leaves half a file behind), and under a lock where two writers could meet (an advisory
`flock` on a lock file beside what they write, released by the kernel if the holder dies)."""

from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from sumo_net.errors import InputError

PARTIAL_SUFFIX = ".partial"

SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")
"""A name from an input that becomes a file or folder name: one path component, no '/', no '..',
no leading dot or dash."""


def is_safe_name(name: object) -> bool:
    """Whether `name` (a run name, a case id) can be used as a file name without leaving its folder."""
    return isinstance(name, str) and SAFE_NAME.fullmatch(name) is not None


def atomic_write(path: str | Path, write: Callable[[IO], Any], binary: bool = False) -> Path:
    """Call `write(file)` on a temporary file beside `path` (text, or bytes when `binary`: numpy's
    savez, torch.save, a figure), then rename it to `path`; on failure nothing is left behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=PARTIAL_SUFFIX, dir=path.parent)
    try:
        with os.fdopen(handle, "wb") if binary else os.fdopen(handle, "w", newline="") as f:
            write(f)
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except OSError as error:
        if error.filename is None:  # a failed write (a full disk) names no file: name this one
            raise OSError(error.errno, error.strerror, str(path)) from error
        raise
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)
    return path


def write_json(path: str | Path, data: Any) -> Path:
    """JSON, indented, numpy scalars as floats."""
    return atomic_write(path, lambda f: f.write(json.dumps(data, indent=2, default=float) + "\n"))


def write_csv(path: str | Path, table: Any) -> Path:
    """A pandas DataFrame as CSV, without its index."""
    return atomic_write(path, lambda f: table.to_csv(f, index=False))


def save_figure(fig: Any, out: str | Path, dpi: int = 110) -> Path:
    """Write a matplotlib figure as PNG atomically, and close it."""
    import matplotlib.pyplot as plt

    try:
        return atomic_write(out, lambda f: fig.savefig(f, dpi=dpi, format="png"), binary=True)
    finally:
        plt.close(fig)


def lock_path(path: str | Path) -> Path:
    """The lock file of `path`: `.NAME.lock` beside a file, `.lock` inside a folder."""
    path = Path(path)
    return path / ".lock" if path.is_dir() else path.with_name(f".{path.name}.lock")


@contextmanager
def locked(path: str | Path, wait: bool, what: str) -> Iterator[None]:
    """Hold an exclusive lock on `path` (a file or a folder) for the block.

    `wait`: block until another holder is done (appends: both writers' data land); otherwise raise
    `InputError` at once, naming `what` and the holder's pid (a run folder: one run at a time).
    """
    lock = lock_path(path)
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "?"
            raise InputError(f"{path}: {what} is in use by another process (pid {holder})") from None
        handle.seek(0)
        handle.truncate()
        handle.write(str(os.getpid()))
        handle.flush()
        try:
            yield
        finally:
            handle.truncate(0)
            fcntl.flock(handle, fcntl.LOCK_UN)


def remove_partials(folder: str | Path, names: Sequence[str] | None = None) -> list[Path]:
    """Delete the temporary files and staging folders that killed writers left: in `folder` and below
    it, or only those of the files `names` in `folder`. Call it holding the lock of what it cleans, so
    that no live writer's file is among them."""
    folder = Path(folder)
    if names is None:
        stale = sorted(folder.rglob(f".*{PARTIAL_SUFFIX}"))
    else:
        stale = sorted(p for name in names for p in folder.glob(f".{name}.*{PARTIAL_SUFFIX}"))
    for path in stale:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    return stale


def write_folder(out: str | Path, write: Callable[[Path], Any], marker: str) -> Any:
    """Build a folder of results as a whole: `write(staging)` fills a staging folder beside `out`,
    which then replaces `out`, so a reader sees the old folder or the new one, never a mix.

    `out` may only be replaced if it is missing or holds the file `marker` that this function leaves
    in every folder it makes; anything else (a user's folder) is refused, never deleted.
    """
    out = Path(out)
    if out.exists() and not (out / marker).is_file():
        raise InputError(f"{out}: exists and was not made by this command (no {marker}): not replaced")
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=PARTIAL_SUFFIX, dir=out.parent))
    try:
        result = write(staging)
        (staging / marker).touch()
        if out.exists():
            retired = staging.with_name(f"{staging.name}.old")
            os.replace(out, retired)
            os.replace(staging, out)
            shutil.rmtree(retired)
        else:
            os.replace(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return result
