"""A bench result file that several runs share (one section or one entry per run): each run changes
its part of the file as it stands when the run writes, under the file's lock, and replaces it whole.

Two runs of `bench/reward_roads.py` (or of `bench/reward_terms.py --only`) at once used to lose one
run's part: each read the file at its start and wrote it back minutes later with only its own part
new. Here the read, the change and the rename happen under one exclusive lock
(`sumo_net.files.locked`, an `flock` on `bench/.NAME.lock`, released by the kernel if the holder
dies), and the file is written to a temporary name and renamed (`sumo_net.files.atomic_write`), so a
reader or a killed writer never sees half a file.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sumo_net.files import atomic_write, locked


@contextmanager
def shared_file(path: Path) -> Iterator[str | None]:
    """Hold `path`'s lock for the block and give its text as it stands (None when it does not exist
    yet); write the changed text with `replace_text` inside the block. A second writer waits, saying
    so on stderr, and then reads what the first one wrote."""
    with locked(path, wait=True, what="a shared bench file"):
        yield path.read_text() if path.is_file() else None


def replace_text(path: Path, text: str) -> None:
    """`path`'s text replaced whole, atomically (call it inside `shared_file(path)`)."""
    atomic_write(path, lambda f: f.write(text))
