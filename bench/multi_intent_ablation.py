"""What Σ-GIRL's term adds to, or costs, the constants' likelihood in the clustering (issue 29).

On bench/multi_intent.py's sets and cached rollouts (3 styles × 10 drivers × 10 episodes, seeds 0–2,
`--constants intention`), the EM alone (`irl.multi_intent_constants.select_intentions`, K by BIC over
1..6; no bootstrap, no optimum drives) for each likelihood, without rules and with the rule split
(`--rules`), and for the split at other rule weights. Per seed and variant, scored against the true
styles (read here only):

- K found, the ARI, and BIC's margin from the chosen K to the runner-up (how firmly K is chosen);
- the GIRL part and the Gaussian part of ℓ (each z-weighted, Σ_ik z_ik log p_ik) at K = 3 and
  K = 4, from one EM with each K: which of the two terms pays for a fourth intention;
- the least posterior of a driver's assigned intention (how near a driver is to changing sides), and
  how many drivers sit elsewhere than under `constants` alone;
- the stop order (each intention labelled by its drivers' majority style; aggressive > normal >
  conservative in ω_stop, as bench/multi_intent.py's), and the clustering's CPU seconds.

    python bench/multi_intent_ablation.py [--seeds 0 1 2]

Writes bench/multi_intent_ablation.md and .json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.multi_intent import STYLES, head_commit, labelled_units  # noqa: E402

HERE = Path(__file__).resolve().parent
FEATURES = ("stop", "comfort_over_b_c", "overspeed_linear")
VARIANTS = (
    ("constants", {}),
    ("girl+constants", {}),
    ("girl-pooled+constants", {}),
    ("girl-pooled+constants", {"stop": 1.0, "overspeed_linear": 2.0}),
    ("girl-pooled+constants", {"stop": 1.0, "overspeed_linear": 3.0}),
    ("girl-pooled+constants", {"stop": 1.0, "overspeed_linear": 10.0}),
)
"""(likelihood, rules): the three likelihoods on the simplex, then `girl-pooled+constants` under the
split at overspeed_linear = 2 × stop (about twice the exact-penalty bound 1/k ≤ 1.16:
docs/multi_intent.md) and at other rule weights."""


def parts(gradients, own: np.ndarray, fit) -> dict[str, float]:
    """The z-weighted GIRL and Gaussian parts of ℓ at a fit (its grid indices recovered from ω)."""
    from irl.multi_intent_constants import log_densities

    z, configs = fit.responsibilities, list(fit.configs)
    index = np.array([int(np.argmin(np.abs(gradients.grid - w).sum(axis=1))) for w in fit.weights])
    gauss = log_densities(gradients, configs, index, own, z, "constants")
    whole = log_densities(gradients, configs, index, own, z, fit.likelihood)
    girl = whole - gauss if fit.likelihood != "constants" else np.zeros_like(gauss)
    return {"girl": float(np.sum(z * girl)), "gauss": float(np.sum(z * gauss))}


def variant_row(units: list, styles: np.ndarray, likelihood: str, rules: dict, seed: int) -> dict:
    """One seed × variant: the module docstring's scores (and each driver's membership)."""
    from irl.cluster_agreement import adjusted_rand_index
    from irl.multi_intent_constants import driver_constants, fit_k, pooled_gradients
    from irl.reward_fit import rule_columns

    cpu = time.process_time()
    gradients = pooled_gradients(units, FEATURES, rule_columns(rules, FEATURES))
    own = driver_constants(units)
    fits = {k: fit_k(gradients, own, k, likelihood, "BIC", seed) for k in range(1, 7)}
    seconds = time.process_time() - cpu  # select_intentions' work, its fits kept for the parts
    fit = min(fits.values(), key=lambda f: f.criterion)
    found = fit.responsibilities.argmax(axis=1)
    ordered = sorted(f.criterion for f in fits.values())
    majority = [Counter(styles[found == k]).most_common(1)[0][0] if np.any(found == k) else None
                for k in range(len(fit.weights))]  # fmt: skip
    at = {k: parts(gradients, own, fits[k]) for k in (3, 4)}
    return {
        "seed": seed, "likelihood": likelihood, "rules": rules, "k": len(fit.weights),
        "ari": adjusted_rand_index(list(found), list(styles)), "bic_margin": ordered[1] - ordered[0],
        "girl_3": at[3]["girl"], "girl_4": at[4]["girl"], "gauss_3": at[3]["gauss"],
        "gauss_4": at[4]["gauss"], "least_posterior": float(fit.responsibilities.max(axis=1).min()),
        "stop_order": stop_order(majority, fit.weights[:, 0]), "members": found.tolist(),
        "weights": np.round(fit.weights, 4).tolist(), "clustering_cpu_s": seconds,
    }  # fmt: skip


def stop_order(majority: list, stop: np.ndarray) -> bool:
    """Every style a majority somewhere and ω_stop ordered as `STYLES` over every pair of them."""
    rank = [STYLES.index(s) if s is not None else -1 for s in majority]
    if set(rank) != set(range(len(STYLES))):
        return False
    return all(
        stop[a] > stop[b] for a in range(len(rank)) for b in range(len(rank)) if rank[a] < rank[b]
    )


def main() -> None:

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    rows = []
    for seed in args.seeds:
        units, truth = labelled_units(seed, FEATURES, args.workers)
        styles = np.array(truth)
        alone = None
        for likelihood, rules in VARIANTS:
            row = variant_row(units, styles, likelihood, rules, seed)
            alone = row["members"] if (likelihood, rules) == ("constants", {}) else alone
            row["moved"] = moved(alone, row["members"])
            rows.append(row)
            print({k: v for k, v in row.items() if k not in ("members", "weights")}, flush=True)
        write(rows, "python bench/multi_intent_ablation.py " + " ".join(sys.argv[1:]))


def moved(reference: list[int], members: list[int]) -> int:
    """Drivers whose intention differs from the reference's, under the best matching of the labels."""
    from itertools import permutations

    a, b = np.array(reference), np.array(members)
    labels = range(max(a.max(), b.max()) + 1)
    return min(int(np.sum(np.array([p[x] for x in b]) != a)) for p in permutations(labels))


def write(rows: list[dict], command: str) -> None:
    """bench/multi_intent_ablation.md (dated, with the commit) and .json."""
    import pandas as pd

    from apprentice.report.blocks import markdown_table

    (HERE / "multi_intent_ablation.json").write_text(json.dumps(rows, indent=1) + "\n")
    table = pd.DataFrame(rows).drop(columns=["members"])
    table["rules"] = [",".join(f"{k}={v:g}" for k, v in r.items()) or "none" for r in table["rules"]]
    table["weights"] = [
        " / ".join(" · ".join(f"{x:.3f}" for x in w) for w in ws) for ws in table["weights"]
    ]
    text = [
        "# What GIRL's term adds to the constants' likelihood (issue 29)", "",
        f"`{command}` — {time.strftime('%Y-%m-%d')}, commit {head_commit()}, 2 cores shared with other "
        "jobs (CPU s under load). Method: the docstring of `bench/multi_intent_ablation.py`; "
        "`moved`: drivers elsewhere than under `constants` alone without rules.", "",
        markdown_table(table), "",
    ]  # fmt: skip
    (HERE / "multi_intent_ablation.md").write_text("\n".join(text))


if __name__ == "__main__":
    main()
