"""Can Σ-GIRL's likelihood tell the styles apart when each style's constants and ω are known?

The labelled bound of `irl.multi_intent_constants`'s E-step, on bench/multi_intent.py's sets and cached
rollouts (3 styles × 10 drivers × 10 episodes, seeds 0–2). With the true styles read here (never by the
clustering), per style s: its constants c_s (b_c and k the medians, d* the mean, over its drivers' good
stopped episodes, `irl.demo_constants.constants_of`) and its ω_s = argmin_ω Σ_{i ∈ s} L_i(ω; c_s)
(the simplex grid). Then, per driver, the share of the 30 put in their own style by:

- `girl, own constants`: argmin_s L_i(ω_s; c_s) (the `girl` likelihood's E-step at the true answer);
- `girl, fixed constants`: the same with every c_s the default `RewardConfig` (Σ-GIRL as shipped);
- `best fit under c_s`: argmin_s min_ω L_i(ω; c_s) (which constants let GIRL explain the driver best);
- `best fit, with log det`: the same on the whole Gaussian −2 log density, L_i + Σ_k log Σ_i(ω)_kk
  (the normaliser the Mahalanobis form drops, which differs between constants);
- `constants`: the nearest c_s to the driver's own measured constants, in units of the pooled
  within-style spread (the `constants` likelihood's E-step at the true answer).

    python bench/multi_intent_oracle.py [--seeds 0 1 2]
        [--features stop,comfort_over_b_c,overspeed_linear]

Writes bench/multi_intent_oracle.md and .json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.multi_intent import STYLES, head_commit, labelled_units  # noqa: E402

HERE = Path(__file__).resolve().parent


def style_configs(units: list, styles: np.ndarray) -> list:
    """Each style's constants c_s: `intention_constants` with its drivers' responsibility 1."""
    from irl.multi_intent_constants import intention_constants

    return [intention_constants(units, (styles == s).astype(float)) for s in range(len(STYLES))]


def shares(gradients, units: list, styles: np.ndarray) -> dict[str, float]:
    """The five shares of the module docstring for one seed."""
    from irl.multi_intent_constants import driver_constants, measured_key
    from irl.reward_config import DEFAULT_REWARD_CONFIG

    own_configs = style_configs(units, styles)
    out = {}
    for name, configs in (("girl, own constants", own_configs),
                          ("girl, fixed constants", [DEFAULT_REWARD_CONFIG] * len(STYLES))):  # fmt: skip
        tables = [gradients.of(c)[2] for c in configs]  # each (n, M)
        at = np.column_stack([t[:, np.argmin(t[styles == s].sum(axis=0))] for s, t in enumerate(tables)])
        out[name] = float(np.mean(at.argmin(axis=1) == styles))
    best = np.column_stack([gradients.of(c)[2].min(axis=1) for c in own_configs])
    out["best fit under c_s"] = float(np.mean(best.argmin(axis=1) == styles))
    whole = np.column_stack([_with_log_det(gradients, c) for c in own_configs])
    out["best fit, with log det"] = float(np.mean(whole.argmin(axis=1) == styles))
    measured = driver_constants(units)[:, gradients.read]
    means = np.array([measured_key(c) for c in own_configs])[:, gradients.read]
    spread = np.sqrt(np.mean((measured - means[styles]) ** 2, axis=0))
    distance = np.linalg.norm((measured[:, None] - means[None]) / spread, axis=2)
    out["constants"] = float(np.mean(distance.argmin(axis=1) == styles))
    return out


def _with_log_det(gradients, config) -> np.ndarray:
    """(n,) min over the grid of L_i(ω; c) + Σ_k log Σ_i(ω)_kk, the diagonal Σ of
    `irl.multi_intent.statistic` (φ-scaled as the table)."""
    _, drivers, table = gradients.of(config)
    covariance = np.stack([d.covariance for d in drivers])  # (n, d, q, q)
    n, d, q, _ = covariance.shape
    outer = (gradients.grid[:, :, None] * gradients.grid[:, None, :]).reshape(-1, q * q)  # (M, q²)
    variance = (covariance.reshape(n * d, q * q) @ outer.T).reshape(n, d, -1)
    return (table + np.log(np.maximum(variance, 1e-300)).sum(axis=1)).min(axis=1)


def main() -> None:
    from irl.multi_intent_constants import pooled_gradients

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--features", default="stop,comfort_over_b_c,overspeed_linear")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    features = tuple(args.features.split(","))
    rows = []
    for seed in args.seeds:
        units, truth = labelled_units(seed, features, args.workers)
        styles = np.array([STYLES.index(style) for style in truth])
        rows.append({"seed": seed, **shares(pooled_gradients(units, features), units, styles)})
        print(rows[-1], flush=True)
    write(rows, "python bench/multi_intent_oracle.py " + " ".join(sys.argv[1:]))


def write(rows: list[dict], command: str) -> None:
    """bench/multi_intent_oracle.md (dated, with the commit) and .json."""
    import pandas as pd

    from apprentice.report.blocks import markdown_table

    (HERE / "multi_intent_oracle.json").write_text(json.dumps(rows, indent=1) + "\n")
    text = [
        "# Σ-GIRL's likelihood with each style's constants and ω known (issue 29)", "",
        f"`{command}` — {time.strftime('%Y-%m-%d')}, commit {head_commit()} (no timing "
        "here). Share of the 30 drivers put in their own style; method: the "
        "docstring of `bench/multi_intent_oracle.py`.", "",
        markdown_table(pd.DataFrame(rows)), "",
    ]  # fmt: skip
    (HERE / "multi_intent_oracle.md").write_text("\n".join(text))


if __name__ == "__main__":
    main()
