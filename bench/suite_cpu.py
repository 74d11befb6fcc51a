"""Where `make test`'s CPU goes: a pytest plugin that records each test phase's CPU seconds, and a
report of them (bench/test_suite.md).

CPU seconds rather than wall seconds, since the 2-core machine is shared: a test's own process (user +
sys) and the processes it waited for (`RUSAGE_CHILDREN`: the `apprentice` command in a subprocess,
rollout pool workers, netconvert), for setup, call and teardown; also each xdist worker's collection.
One JSON file per worker process into the folder `$SUITE_CPU_DIR`:

    SUITE_CPU_DIR=/tmp/cpu PYTHONPATH=. PYTEST_ADDOPTS="-p bench.suite_cpu" make test
    python bench/suite_cpu.py /tmp/cpu 40
"""

from __future__ import annotations

import collections
import json
import os
import resource
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

_ROWS: list[tuple[str, str, float, float]] = []
"""(test id, phase, own CPU s, waited-for children's CPU s), in the order the phases ran."""
_COLLECTION: dict[str, float] = {}


def _cpu_s() -> tuple[float, float]:
    """(this process's, its reaped children's) user + sys CPU seconds so far."""
    own, children = (resource.getrusage(who) for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime, children.ru_utime + children.ru_stime


def _timed(node: str, phase: str) -> Iterator[None]:
    before = _cpu_s()
    yield
    after = _cpu_s()
    _ROWS.append((node, phase, after[0] - before[0], after[1] - before[1]))


@pytest.hookimpl(hookwrapper=True)
def pytest_collection(session: pytest.Session) -> Iterator[None]:
    before = _cpu_s()
    yield
    _COLLECTION.update(own_s=_cpu_s()[0] - before[0], before_s=before[0])


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item: pytest.Item) -> Iterator[None]:
    yield from _timed(item.nodeid, "setup")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Iterator[None]:
    yield from _timed(item.nodeid, "call")


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item: pytest.Item) -> Iterator[None]:
    yield from _timed(item.nodeid, "teardown")


def pytest_unconfigure(config: pytest.Config) -> None:
    folder = os.environ.get("SUITE_CPU_DIR")
    if folder:
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        own, children = _cpu_s()
        record = {"rows": _ROWS, "collection": _COLLECTION, "own_s": own, "children_s": children}
        (Path(folder) / f"{worker}.json").write_text(json.dumps(record))


def report(folder: Path, top: int) -> str:
    """Per worker its total and its collection; the sums; the `top` modules and test phases by CPU s."""
    lines, rows = [], []
    for path in sorted(folder.glob("*.json")):
        record = json.loads(path.read_text())
        collected = record["collection"].get("own_s", 0.0)
        lines.append(f"{path.stem}: own {record['own_s']:.1f} s, children {record['children_s']:.1f} s, "
                     f"collection {collected:.1f} s")  # fmt: skip
        rows += record["rows"]
    own, children = sum(r[2] for r in rows), sum(r[3] for r in rows)
    lines.append(f"tests: {own + children:.1f} CPU-s ({own:.1f} own, {children:.1f} children)")
    modules: collections.Counter[str] = collections.Counter()
    phases: collections.Counter[str] = collections.Counter()
    for node, phase, own_s, children_s in rows:
        modules[node.split("::")[0]] += own_s + children_s
        phases[f"{phase:8} {node}"] += own_s + children_s
    lines += [f"{s:6.1f}  {m}" for m, s in modules.most_common(top)]
    lines += [f"{s:6.1f}  {p}" for p, s in phases.most_common(top)]
    return "\n".join(lines)


if __name__ == "__main__":
    print(report(Path(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 30))
