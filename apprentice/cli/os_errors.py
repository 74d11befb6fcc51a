"""The operating system's errors on files (a full disk, a read-only or forbidden folder, a path too
long, a symbolic link loop) as the one line the CLI prints (`apprentice.cli.main`), naming the path."""

from __future__ import annotations

import errno
import re
import shutil
from pathlib import Path

from sumo_net.files import PARTIAL_SUFFIX

EXIT_OS_ERROR = 74
"""An operating system's error on a file (sysexits.h's `EX_IOERR`): not the input's fault, nor a bug."""

TEMPORARY_NAME = re.compile(rf"\.(?P<name>.+)\.[a-z0-9_]{{8}}({re.escape(PARTIAL_SUFFIX)}(\.old)?)?")
"""A temporary file's or staging folder's name (`.NAME.` + tempfile's 8 random characters [+ the
suffix]): what `sumo_net.files` and the scenario builds write before renaming it to NAME."""


LOCK_NAME = re.compile(r"\.(?P<name>.+)\.lock")
"""The lock file of NAME (`sumo_net.files.lock_path`): `.NAME.lock` beside it."""


def final_path(path: object) -> str:
    """`path` with each temporary name in it (`TEMPORARY_NAME`) as the name it is renamed to, and a
    lock file (`LOCK_NAME`, or `.lock` in a folder) as what it locks: the file or folder a person
    asked for."""
    parts = [p for p in Path(str(path)).parts if p != ".lock"]
    pattern = (TEMPORARY_NAME, LOCK_NAME)
    named = [next((m["name"] for r in pattern if (m := r.fullmatch(p))), p) for p in parts]
    return str(Path(*named))


def os_error_line(error: OSError, output: object = None) -> str:
    """One line for an operating system's error: the path(s) it names (else the command's `output`,
    when known: a write to a full disk names no file), what went wrong and its errno's name, e.g.
    `runs/a/demos.csv: No space left on device (ENOSPC)`. A failed copy of a folder
    (`shutil.Error`, one error per file) is told by its first file's."""
    if isinstance(error, shutil.Error) and error.args and isinstance(error.args[0], list):
        _source, target, why = error.args[0][0]
        found = re.match(r"\[Errno (\d+)\] ([^:]+)", str(why))
        error = OSError(int(found[1]), found[2], target) if found else OSError(0, str(why), target)
    paths = [final_path(name) for name in (error.filename, error.filename2) if name is not None]
    paths = paths or ([str(output)] if output is not None else [])
    code = errno.errorcode.get(error.errno or 0, "")
    problem = " ".join(str(error.strerror or error).split()) + (f" ({code})" if code else "")
    return ": ".join([" -> ".join(paths), problem] if paths else [problem])
