"""Writing result files atomically: a temporary file in the same folder, then a rename, so a crash
never leaves half a file behind."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any


def atomic_write(path: str | Path, write: Callable[[IO], Any], binary: bool = False) -> Path:
    """Call `write(file)` on a temporary file beside `path` (text, or bytes when `binary`: numpy's
    savez, torch.save, a figure), then rename it to `path`; on failure nothing is left behind."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(handle, "wb") if binary else os.fdopen(handle, "w", newline="") as f:
            write(f)
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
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
