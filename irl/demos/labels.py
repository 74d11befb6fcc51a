"""Labels of a person's episodes by the project's success rule (`sumo_net.trajectory.success`).

A success is `good`; any other episode is `bad`, and its `bad_kind` names each part of the rule it
failed, joined by `+` in `BAD_KIND_ORDER`, with the kinds of the SUMO drivers' deliberately bad episodes
where they mean the same (`irl.demos.sumo_drivers`):

- `speeding`: more than 2 % over the limit once at it, or not down to it within 5 s;
- `late_braking` / `hard_acceleration`: |a| over 0.55 g, braking / accelerating;
- `short_stop`: came to rest more than 5 m before the line; `ran_stop`: passed the line;
  `timeout`: still moving at the time limit.
"""

from __future__ import annotations

import numpy as np

from sumo_net.trajectory import Trajectory, success

BAD_KIND_ORDER = ("speeding", "late_braking", "hard_acceleration", "short_stop", "ran_stop", "timeout")
"""Every failed part a label can name, in the order `bad_kind` joins them."""

SEPARATOR = "+"
"""Joins several failed parts in one `bad_kind`, e.g. `speeding+ran_stop`."""


def failed_parts(trajectory: Trajectory) -> tuple[str, ...]:
    """The parts of the success rule the episode failed, as bad kinds (empty for a success)."""
    verdict = success(trajectory)
    parts = []
    if not verdict.speed_ok:
        parts.append("speeding")
    if not verdict.comfort_ok:
        a = trajectory["a"]
        parts.append("late_braking" if -a.min() >= a.max() else "hard_acceleration")
    if not verdict.stopped_in_window:
        ends = {"ran_stop": "ran_stop", "timeout": "timeout"}
        parts.append(ends.get(trajectory.outcome, "short_stop"))
    return tuple(parts)


def label_episode(trajectory: Trajectory, override: str | None = None) -> tuple[str, str]:
    """(label, bad_kind) of an episode: by the success rule, or the label `override` (good | bad).

    A good episode has no bad kind, as in generated sets; a bad one names the parts it failed (none
    when a success is labelled bad by hand).
    """
    parts = failed_parts(trajectory)
    label = override or ("bad" if parts else "good")
    return label, SEPARATOR.join(parts) if label == "bad" else ""


def known_bad_kinds(values: np.ndarray) -> np.ndarray:
    """Whether each `bad_kind` (n,) is empty or `+`-joined kinds of `BAD_KIND_ORDER` → (n,) bool."""
    known = set(BAD_KIND_ORDER)
    distinct, index = np.unique(np.asarray(values, dtype=str), return_inverse=True)
    ok = np.array([v == "" or set(v.split(SEPARATOR)) <= known for v in distinct], dtype=bool)
    return ok[index]
