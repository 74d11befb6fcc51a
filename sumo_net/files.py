"""Result files written safely: atomically (a temporary file in the same folder, then a rename, so a
crash never leaves half a file behind), and under a lock where two writers could meet (an advisory
`flock` on a lock file beside what they write, released by the kernel if the holder dies).

One rule for owning a folder: a command writes into or replaces only a folder it made, marked by a
file it leaves there (`check_owned`, `claim_folder`, `write_folder`), and cleans up only what its
writers named as partial (`remove_partials`); hidden entries and the targets of symbolic links are
never touched.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import sys
import tempfile
import threading
import tomllib
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from sumo_net.errors import InputError

PARTIAL_SUFFIX = ".partial"

MAX_NAME_CHARS = 100
"""The longest name from an input that becomes part of a file name: file systems allow 255 bytes,
and a name gets prefixes and suffixes (a policy's, `.fcd.xml`, a temporary file's)."""

SAFE_NAME = re.compile(rf"[A-Za-z0-9][A-Za-z0-9._-]{{0,{MAX_NAME_CHARS - 1}}}")
"""A name from an input that becomes a file or folder name: one path component, no '/', no '..',
no leading dot or dash, at most `MAX_NAME_CHARS` characters."""

SAFE_NAME_RULE = f"letters, digits, . _ -; at most {MAX_NAME_CHARS} characters"
"""`SAFE_NAME` in words, for the message that refuses a name."""


def is_safe_name(name: object) -> bool:
    """Whether `name` (a run name, a case id) can be used as a file name without leaving its folder."""
    return isinstance(name, str) and SAFE_NAME.fullmatch(name) is not None


def make_folder(folder: Path) -> None:
    """`folder` and its parents made where missing (`mkdir -p`). A name on the way that exists but
    is no folder raises the error that says why (a symbolic link loop: ELOOP), not mkdir's EEXIST."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError as error:
        os.stat(error.filename)  # raises ELOOP for a link loop; a plain file is EEXIST below
        raise


def atomic_write(path: str | Path, write: Callable[[IO], Any], binary: bool = False) -> Path:
    """Call `write(file)` on a temporary file beside `path` (text, or bytes when `binary`: numpy's
    savez, torch.save, a figure), then rename it to `path`; on failure nothing is left behind."""
    path = Path(path)
    make_folder(path.parent)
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


def lock_path(path: str | Path, beside: bool = False) -> Path:
    """The lock file of `path`: `.lock` inside a folder that exists and is never replaced (a run
    folder, a cache), `.NAME.lock` beside a file or, with `beside`, beside a folder that may not exist
    yet or is replaced whole (an output folder: two writers must agree on the lock before it exists)."""
    path = Path(path)
    return path / ".lock" if path.is_dir() and not beside else path.with_name(f".{path.name}.lock")


_held = threading.local()
"""The lock files this thread holds (resolved paths): `locked` within `locked` on the same path
(`report` evaluating first) goes on rather than waiting for itself."""


@contextmanager
def locked(path: str | Path, wait: bool, what: str, beside: bool = False) -> Iterator[None]:
    """Hold an exclusive lock on `path` (a file or a folder; `beside`: see `lock_path`) for the block.

    `wait`: block until another holder is done, saying so on stderr (a command that writes one result:
    both writers' results land, one after the other); otherwise raise `InputError` at once, naming
    `what` and the holder's pid (a pipeline: one run at a time). Re-entrant within a thread.
    """
    lock = lock_path(path, beside)
    make_folder(lock.parent)
    key = lock.resolve()
    held = _held.__dict__.setdefault("paths", set())
    if key in held:
        yield
        return
    with open(lock, "a+") as handle:
        _acquire(handle, path, wait, what)
        held.add(key)
        try:
            yield
        finally:
            held.discard(key)
            handle.truncate(0)
            fcntl.flock(handle, fcntl.LOCK_UN)


def _acquire(handle: IO, path: str | Path, wait: bool, what: str) -> None:
    """Take the flock of the open lock file `handle` and write this process's pid into it."""
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "?"
        if not wait:
            raise InputError(f"{path}: {what} is in use by another process (pid {holder})") from None
        print(f"waiting for {path}: {what} is in use by another process (pid {holder})", file=sys.stderr)
        fcntl.flock(handle, fcntl.LOCK_EX)
    handle.seek(0)
    handle.truncate()
    handle.write(str(os.getpid()))
    handle.flush()


def remove_partials(
    folder: str | Path, names: Sequence[str] | None = None, below: bool = True
) -> list[Path]:
    """Delete the temporary files and staging folders that killed writers left: the entries named
    `.NAME.….partial` (the only names `atomic_write` and `write_folder` give them, the mark that this
    project made them) in `folder` and, when `below`, in its folders, or only those of the files
    `names` in `folder`.

    Nothing else is touched: a symbolic link is neither deleted nor entered, nor is a hidden folder
    (`.git`, a user's `.ssh`). Call it holding the lock that every writer under `folder` holds (a run
    folder's: `apprentice.pipeline.run_lock`), so that no live writer's file is among them.
    """
    folder = Path(folder)
    if names is not None:
        stale = [p for name in names for p in folder.glob(f".{name}.*{PARTIAL_SUFFIX}")]
    elif below:
        stale = []
        for parent, folders, files in os.walk(folder):  # os.walk follows no link
            stale += [Path(parent, n) for n in [*folders, *files] if _is_partial(n)]
            folders[:] = [n for n in folders if not n.startswith(".")]
    else:
        stale = [p for p in folder.iterdir() if _is_partial(p.name)]
    stale = sorted(p for p in stale if not p.is_symlink())
    for path in stale:
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    return stale


def _is_partial(name: str) -> bool:
    return name.startswith(".") and name.endswith(PARTIAL_SUFFIX)


def check_owned(
    out: str | Path,
    marker: str,
    what: str = "this command",
    legacy: Callable[[Path], bool] | None = None,
) -> None:
    """The one rule for a folder a command writes into or replaces: `out` must be missing, an empty
    folder, or hold the file `marker` that the command leaves in every folder it makes (`legacy`
    recognises one made before the marker existed, which is then marked). Anything else (a file, a
    symbolic link, a user's folder, a folder with hidden entries only) is refused with one line
    naming `what`, before anything is written: never deleted, replaced or written into.
    """
    out = Path(out)
    if out.is_symlink():
        raise InputError(f"{out}: is a symbolic link: {what} neither writes through it nor replaces it")
    try:
        out.stat()  # not `exists()`, which takes a link loop or a path too long for a missing folder
    except FileNotFoundError:
        return
    if not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder: not replaced")
    if (out / marker).is_file() or not any(out.iterdir()):
        return
    if legacy is not None and legacy(out):
        (out / marker).touch()
        return
    raise InputError(f"{out}: exists and was not made by {what} (no {marker}): not replaced")


def claim_folder(
    out: str | Path, marker: str, what: str, legacy: Callable[[Path], bool] | None = None
) -> Path:
    """A folder written in place (an evaluation, a sweep): `check_owned`, then made and marked."""
    out = Path(out)
    check_owned(out, marker, what, legacy)
    make_folder(out)
    (out / marker).touch()
    return out


def write_folder(out: str | Path, write: Callable[[Path], Any], marker: str, what: str = "") -> Any:
    """Build a folder of results as a whole: `write(staging)` fills a staging folder beside `out`,
    which then replaces `out`, so a reader sees the old folder or the new one, never a mix.

    `out` may only be replaced under `check_owned`'s rule (missing, empty, or holding the `marker`
    that this function leaves in every folder it makes); anything else is refused, never deleted.
    Call it holding `out`'s lock (`locked(out, …, beside=True)`) where two writers could meet.
    """
    out = Path(out)
    check_owned(out, marker, what or "this command")
    make_folder(out.parent)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=PARTIAL_SUFFIX, dir=out.parent))
    try:
        result = write(staging)
        (staging / marker).touch()
        if out.exists():
            retired = staging.with_suffix(f".old{PARTIAL_SUFFIX}")
            os.replace(out, retired)
            os.replace(staging, out)
            shutil.rmtree(retired)
        else:
            os.replace(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return result


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """The TOML table of the file at `path` (`read_toml_text`'s table)."""
    return read_toml_text(path, what)[1]


def read_toml_text(path: Path, what: str) -> tuple[str, dict[str, Any]]:
    """The text of the TOML file at `path` and its table; `InputError` naming the file when it is
    absent ("no such `what`"), unreadable or malformed. `what` names the kind: "config file"."""
    try:
        text = path.read_text()
        return text, tomllib.loads(text)
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what}") from None
    except OSError as error:
        raise InputError(f"{path}: cannot read the {what} ({error.strerror})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(f"{path}: malformed TOML ({error})") from None
