"""Which estimate of d* from a style's demonstrations lands nearer its drivers' rest on the unseen cases:
the median of the good stopped demonstrations' rests or their mean (`irl.demo_constants`' d*, chosen
on this bench's numbers)? No planning: the optimum of bench/reward_test_roads.py
rests within 0.006 m of d*, so its paired stop-distance gap is d*'s distance to the population's rest.

Per style × seed × demonstration count: the good stopped demonstrations' rests (`episode_constants`, m),
their median and mean, their skew (a symmetric spread, skew ≈ 0, lets both estimate one centre: the
rest is the drawn jmStoplineGap, uniform, plus a small overshoot, and a flat draw's sample median has
about 3× the sample mean's variance), and the drawn population's paired rest (`style_drives(...,
"drawn")`, each case's drivers at their median, the median over the cases: the reading of
bench/reward_test_roads.md). b_c's and k's median, mean and skew beside them: would the mean serve them
too? `--populations`: the paired rest of other drawn populations of 500 drivers (the stream's seed; 0
the bench's), the reading's own sampling error.

    python bench/d_star_rests.py [--seeds 0 1 2] [--episodes 150] [--work /tmp/reward_test_roads]
        [--populations 0]

Prints a markdown table (the demonstrations made once in `--work`, as bench/reward_test_roads.py's).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.reward_terms import unseen_cases  # noqa: E402
from bench.reward_test_roads import (  # noqa: E402
    DEMOS,
    STYLES,
    case_medians,
    per_case,
    style_demos,
    style_drives,
)


def skew(x: np.ndarray) -> float:
    """(E,) → the sample skewness m₃ / m₂^1.5 (1; 0 for a symmetric spread; `scipy.stats.skew`)."""
    return float(scipy.stats.skew(x))


def population_rest(cases: list, style: str, population: int) -> float:
    """The drawn population's paired rest (m): each case's drivers at their median stop distance, the
    median over the cases (`population`: the drivers' stream seed, `style_drives`)."""
    frame = per_case(style_drives(cases, style, "drawn", population))
    return float(case_medians(frame, len(cases))["stop_distance_m"].median())


def rest_row(style: str, seed: int, episodes: int, work: Path, target: float) -> dict:
    """One style × seed: its demonstrations' constants' medians, means and skews, against `target`."""
    from irl.demo_constants import episode_constants, good_stopped

    good = good_stopped(style_demos(style, seed, work, episodes))
    values = episode_constants(good)  # (E, 3): peak braking m/s², stop distance m, cruise/limit
    median, mean = np.median(values, axis=0), values.mean(axis=0)
    return {
        "style": style, "seed": seed, "episodes": episodes, "good": len(good),
        "rest_sd_m": values[:, 1].std(ddof=1), "rest_skew": skew(values[:, 1]),
        "d_star_median_m": median[1], "d_star_mean_m": mean[1], "drivers_paired_rest_m": target,
        "median_off_m": abs(median[1] - target), "mean_off_m": abs(mean[1] - target),
        "b_c_median_ms2": median[0], "b_c_mean_ms2": mean[0], "b_c_skew": skew(values[:, 0]),
        "k_median": median[2], "k_mean": mean[2], "k_skew": skew(values[:, 2]),
    }  # fmt: skip


def main() -> None:
    from apprentice.report.blocks import markdown_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, nargs="+", default=[DEMOS])
    parser.add_argument("--work", type=Path, default=Path("/tmp/reward_test_roads"))
    parser.add_argument("--populations", type=int, nargs="+", default=[0])
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    cases = unseen_cases(6, 1)
    rests = {s: [population_rest(cases, s, p) for p in args.populations] for s in STYLES}
    for style, values in rests.items():
        print(f"{style}: the drawn populations' paired rests (m), seeds {args.populations}: "
              + ", ".join(f"{v:.3f}" for v in values))  # fmt: skip
    targets = {style: values[0] for style, values in rests.items()}
    table = pd.DataFrame([
        rest_row(style, seed, n, args.work, targets[style])
        for style in STYLES for seed in args.seeds for n in args.episodes
    ])  # fmt: skip
    print(markdown_table(table, digits=3))
    for n, part in table.groupby("episodes"):
        rms = {k: float(np.sqrt((part[f"{k}_off_m"] ** 2).mean())) for k in ("median", "mean")}
        nearer = int((part["mean_off_m"] < part["median_off_m"]).sum())
        print(f"\n{n} demonstrations: the mean nearer the drivers' rest in {nearer}/{len(part)}; rms "
              f"distance median {rms['median']:.3f} m, mean {rms['mean']:.3f} m")  # fmt: skip


if __name__ == "__main__":
    main()
