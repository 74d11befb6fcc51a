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
(2) Per style and source (its demonstrations on the training roads; on the unseen roads its preset
and `DRAWN_PER_CASE` drawn drivers per case, bench/reward_test_roads.py's `drawn`): the medians of v
(m/s) and of the braking −a (m/s²) at x m before the episode's rest, the headway curve's v_h at x
(`irl.reward_terms.headway_speed`, b_c and τ from the demonstrations,
`irl.demo_constants`), and each source's headway: τ at b_c (`irl.demo_constants.stop_headway`), its
line over the limit (`headway_line`), and the joint least-squares (β, τ) of the curve with its
deceleration free (`joint_headway`): which of them carries from the training roads to the unseen ones.

Writes bench/approach_profile.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.expert_family import TRAIN_FAMILY  # noqa: E402
from bench.multi_intent import head_commit  # noqa: E402
from bench.reward_terms import fair_cases, unseen_cases  # noqa: E402
from bench.reward_test_roads import STYLES, style_demos, style_drives  # noqa: E402
from sumo_net.ranges import KMH  # noqa: E402

HERE = Path(__file__).resolve().parent
MARKS_M = (40.0, 20.0, 10.0, 5.0, 2.0, 1.0, 0.5)
"""x (m) before the episode's rest where the profile is read."""
LINE_AT_MS = 50.0 * KMH
"""The limit (m/s, 50 km/h) at which `headway_line` reads its τ."""


def rest_row(style: str, good: list, train: list, unseen: list, preset_unseen: list) -> dict:
    """Where the style's drivers rest (m): its demonstrations, its preset on both road sets (on the
    unseen ones its drives `preset_unseen`), and the driver at the middle of its draws
    (`style_drives`' "middle")."""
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
        "preset_unseen_roads_m": median(preset_unseen),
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


def joint_headway(trajectory, b_c: float) -> tuple[float, float]:
    """(β m/s², τ s) of the headway curve with its deceleration free, least squares over the approach's
    steps (`irl.demo_constants.approach`, from braking ≥ b_c / 2): x = (v² − v_r²)/(2β) + τ (v − v_r),
    linear in 1/(2β) and τ. IDM's desired gap toward a standing obstacle, s* = s0 + v T + v²/(2√(a b))
    (Treiber, Hennecke and Helbing 2000), is this curve with β = √(a b) and τ = T, s = x."""
    from irl.demo_constants import approach
    from sumo_net.env import REST_SPEED

    x, v = approach(trajectory, b_c)
    if x.size < 3:
        return float("nan"), float("nan")
    columns = np.stack([0.5 * (v * v - REST_SPEED**2), v - REST_SPEED], axis=1)  # (K, 2)
    (inverse, tau), *_ = np.linalg.lstsq(columns, x, rcond=None)
    return 1.0 / inverse, float(tau)


def headway_line(tau: np.ndarray, limit: np.ndarray) -> tuple[float, float]:
    """The Theil–Sen line (Theil 1950, Sen 1968) of τ (E,) s over the limit the episode rests under
    (E,) m/s: its slope, the median over pairs with v_lim,e ≠ v_lim,f of (τ_e − τ_f) / (v_lim,e −
    v_lim,f) (`scipy.stats.theilslopes`' slope; s per m/s, 0 without two limits), and its τ at
    `LINE_AT_MS`, median_e (τ_e − slope (v_lim,e − 50 km/h)): robust to the few episodes far from
    the driver's plan."""
    two_limits = np.unique(limit).size > 1
    slope = float(scipy.stats.theilslopes(tau, limit).slope) if two_limits else 0.0
    return slope, float(np.median(tau - slope * (limit - LINE_AT_MS)))


def headway_columns(trajectories: list, b_c: float) -> dict:
    """τ at b_c (median), its line over the rest's limit (slope s per m/s, τ at 50 km/h:
    `headway_line`), and the joint fit's β and τ (medians of `joint_headway`)."""
    from irl.demo_constants import stop_headway
    from sumo_net.metrics import column

    tau = np.array([stop_headway(t, b_c) for t in trajectories])
    limit = np.array([column(t, "v_lim")[-1] for t in trajectories])
    slope, at_50 = headway_line(tau, limit)
    beta, joint_tau = np.nanmedian([joint_headway(t, b_c) for t in trajectories], axis=0)
    return {
        "tau_s": float(np.median(tau)), "tau_50kmh_s": at_50, "tau_slope_s_per_ms": slope,
        "joint_beta_ms2": float(beta), "joint_tau_s": float(joint_tau),
    }  # fmt: skip


def profile_rows(style: str, config, sources: dict) -> list[dict]:
    """Per source (name → trajectories): the medians of `profile` at each mark, and the headway's
    constants (`headway_columns`)."""
    rows = []
    for source, trajectories in sources.items():
        values = np.median([profile(t, config) for t in trajectories], axis=0)  # (marks, 3)
        row = {
            "style": style,
            "source": source,
            **headway_columns(trajectories, config.comfortable_decel),
        }
        for mark, (v, brake, v_h) in zip(MARKS_M, values, strict=True):
            row[f"x{mark:g}"] = f"{v:.2f} / {brake:.2f} / {v_h:.2f}"
        rows.append(row)
    return rows


def main() -> None:
    from irl.demo_constants import demo_constants, good_stopped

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
        good, preset_unseen = good_stopped(demos), style_drives(unseen, style)
        rests.append(rest_row(style, good, train, unseen, preset_unseen))
        sources = {
            "demonstrations, training roads": good,
            "preset, unseen roads": preset_unseen,
            "drawn, unseen roads": style_drives(unseen, style, "drawn"),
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
        "m/s, braking −a m/s²; v_h the headway curve of the style's measured b_c, τ and d*, at d* + x). "
        "tau_s: τ at the style's b_c, median over the episodes; tau_50kmh_s, "
        "tau_slope_s_per_ms: its Theil–Sen line over the limit the episode rests under; joint_*: β and "
        "τ fitted together (medians).",
        "",
        markdown_table(pd.DataFrame(profiles), digits=3),
        "",
    ]
    (HERE / "approach_profile.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
