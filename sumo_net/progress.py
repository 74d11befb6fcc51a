"""Progress bars for long work: tqdm on a terminal; in a log (stderr not a terminal), a plain line every
`LOG_INTERVAL` seconds and a last one at the end, without the carriage-return frames tqdm redraws."""

from __future__ import annotations

import sys
import time
from typing import IO, Any

from tqdm import tqdm

LOG_INTERVAL = 5.0
"""Seconds between two progress lines in a log."""


class _LogLines:
    """A file for tqdm that turns its redrawn frames (`\\r` + status) into lines, at most one per
    `interval` s; the frame pending when the bar closes (its final `\\n`) is written then."""

    def __init__(self, stream: IO[str], interval: float) -> None:
        self.stream = stream
        self.interval = interval
        self.encoding = getattr(stream, "encoding", None)
        self._pending = ""
        self._last = -float("inf")

    def write(self, text: str) -> None:
        frame = text.replace("\r", "").rstrip()
        if frame:
            self._pending = frame
            if time.monotonic() - self._last < self.interval:
                return
        elif "\n" not in text:  # tqdm also writes "" between frames
            return
        if self._pending:
            self.stream.write(self._pending + "\n")
            self._pending = ""
            self._last = time.monotonic()

    def flush(self) -> None:
        self.stream.flush()


def progress_bar(
    total: int, desc: str | None, unit: str, disable: bool = False, initial: int = 0
) -> tqdm:
    """A tqdm bar on stderr: the usual one on a terminal, `_LogLines` otherwise."""
    options: dict[str, Any] = {"total": total, "desc": desc, "unit": unit, "disable": disable}
    options["initial"] = initial
    if not sys.stderr.isatty():
        options.update(file=_LogLines(sys.stderr, LOG_INTERVAL), ascii=True, ncols=100)
        options["mininterval"] = LOG_INTERVAL
    return tqdm(**options)
