"""How SUMO's drivers of each style approach the stop, on the training roads (their demonstrations) and
on the unseen roads (the style's preset, as bench/reward_test_roads.py compares): where they rest, and
their speed and braking in the last metres, against the headway curve of the style's measured constants.

Two questions of bench/reward_test_roads.md: (1) why d*, measured on the training demonstrations, misses
where the preset drivers rest on the unseen roads; (2) how the drivers brake in the last 80 m, where the
optimum of a braking cost on a alone arrives sooner (`bench/approach_phases.py`).

    python bench/approach_profile.py [--seed 0] [--work DIR]

(1) Per style: the demonstrations' stop distance (median, 5 and 95 % quantiles), the style's
jmStoplineGap (its preset and `draw.` range, sumo_net/build.py STYLE_PRESETS), and the preset's median
rest on the training roads' and the unseen roads' fair cases, and on the unseen ones the driver with
every drawn attribute at the middle of its draw (bench/reward_test_roads.py's `--references middle`).
(2) Per style and source: the medians of v (m/s) and of the braking −a (m/s²) at x m before the
episode's rest, the headway curve's v_h at x (`irl.reward_terms.headway_speed`, b_c and τ from the
demonstrations, `irl.demo_constants`) and τ of each source (`irl.demo_constants.stop_headway`).

Writes bench/approach_profile.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.expert_family import TRAIN_FAMILY  # noqa: E402
from bench.multi_intent import head_commit  # noqa: E402
from bench.reward_terms import fair_cases, unseen_cases  # noqa: E402
from bench.reward_test_roads import STYLES, style_demos, style_drives  # noqa: E402

HERE = Path(__file__).resolve().parent
MARKS_M = (40.0, 20.0, 10.0, 5.0, 2.0, 1.0, 0.5)
"""x (m) before the episode's rest where the profile is read."""


def rest_row(style: str, good: list, train: list, unseen: list) -> dict:
    """Where the style's drivers rest (m): its demonstrations, its preset on both road sets, and the
    driver at the middle of its draws (`style_drives`' "middle")."""
    from sumo_net.build import STYLE_PRESETS
    from sumo_net.metrics import stop_distance

    preset, draws = STYLE_PRESETS[style]
    lo, hi = map(float, draws["jmStoplineGap"].split())
    demos = np.array([stop_distance(t) for t in good])
    median = lambda ts: float(np.median([stop_distance(t) for t in ts]))  # noqa: E731
    return {
        "style": style,
        "demos_median_m": float(np.median(demos)),
        "demos_q05_q95_m": f"{np.quantile(demos, 0.05):.2f}–{np.quantile(demos, 0.95):.2f}",
        "gap_preset_m": float(preset["jmStoplineGap"]),
        "gap_draw_m": f"{lo:g}–{hi:g}",
        "preset_train_roads_m": median(style_drives(train, style)),
        "preset_unseen_roads_m": median(style_drives(unseen, style)),
        "draw_middle_unseen_roads_m": median(style_drives(unseen, style, "middle")),
    }


def profile(trajectory, config) -> np.ndarray:
    """(len(MARKS_M), 3) v (m/s), −a (m/s²) and v_h (m/s) at each mark before the episode's rest."""
    from irl.reward_terms import State, headway_speed
    from sumo_net.metrics import column

    d, v, a = (column(trajectory, name) for name in ("d_stop", "v", "a"))
    x = d - d[-1]
    at = np.array([int(np.argmax(x <= mark)) for mark in MARKS_M])  # the first state within each mark
    v_h = headway_speed(State(d_stop=np.array(MARKS_M) + config.d_star), config)
    return np.stack([v[at], -a[at], v_h], axis=1)


def profile_rows(style: str, config, sources: dict) -> list[dict]:
    """Per source (name → trajectories): the medians of `profile` at each mark, and τ."""
    from irl.demo_constants import stop_headway

    rows = []
    for source, trajectories in sources.items():
        values = np.median([profile(t, config) for t in trajectories], axis=0)  # (marks, 3)
        tau = np.median([stop_headway(t, config.comfortable_decel) for t in trajectories])
        row = {"style": style, "source": source, "tau_s": float(tau)}
        for mark, (v, brake, v_h) in zip(MARKS_M, values, strict=True):
            row[f"x{mark:g}"] = f"{v:.2f} / {brake:.2f} / {v_h:.2f}"
        rows.append(row)
    return rows


def main() -> None:
    from irl.demo_constants import demo_constants, measured_on

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--work", type=Path, default=Path("/tmp/reward_test_roads"))
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    train, unseen = fair_cases(TRAIN_FAMILY, 1), unseen_cases(6, 1)
    rests, profiles = [], []
    for style in STYLES:
        demos = style_demos(style, args.seed, args.work)
        config = demo_constants(demos, "demos")
        good = demos.select(measured_on(demos.episode_table())).trajectories()
        rests.append(rest_row(style, good, train, unseen))
        sources = {
            "demonstrations, training roads": good,
            "preset, unseen roads": style_drives(unseen, style),
        }
        profiles += profile_rows(style, config, sources)
        print(rests[-1], profiles[-2:], flush=True)
    write_report(rests, profiles, args, (len(train), len(unseen)))


def write_report(rests: list, profiles: list, args, counts: tuple[int, int]) -> None:
    from apprentice.report.blocks import markdown_table

    command = " ".join(["python bench/approach_profile.py", *sys.argv[1:]])
    lines = [
        "# How each style's drivers approach the stop",
        "",
        f"`{command}` (commit {head_commit()}, {time.strftime('%Y-%m-%d')}, 2 cores shared with other "
        f"work). Seed {args.seed}'s demonstrations of each style (150, the good stopped ones) on the 12 "
        f"training roads; the style's preset driver on the {counts[0]} fair cases of the training roads "
        f"and the {counts[1]} of the unseen roads (bench/reward_test_roads.py's).",
        "",
        "Where they rest (m): the demonstrations draw jmStoplineGap per episode; the preset is one "
        "value.",
        "",
        markdown_table(pd.DataFrame(rests), digits=2),
        "",
        "The approach: each cell v / braking / v_h at x m before the episode's rest (medians; v, v_h "
        "m/s, braking −a m/s²; v_h the headway curve of the style's measured b_c, τ and d*, at d* + x).",
        "",
        markdown_table(pd.DataFrame(profiles), digits=3),
        "",
    ]
    (HERE / "approach_profile.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
