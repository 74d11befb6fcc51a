"""Where GIRL's residual and the optimum's braking level come from, without planning a road.

Per style (the demonstrations of `bench/reward_test_roads.py`'s work folder, `demos_<style>_<seed>.csv`,
150 SUMO episodes on the 12 training roads; made there if missing): the MLP θ_E on the good episodes,
the Jacobian J of every term below (demos gradients, γ 0.995, last layer: 17 rows), then

- for each feature set under GIRL's simplex: ω, the scale-free residual, and the braking level b* its
  optimum picks, argmin_b (Σ_i ω_i f_i(b) + ω_stop / 2) / b with f_i(b) = −ϕ_i(a = −b) the per-step
  cost of braking at b (braking from v at a constant b takes v/b of time, v/(2b) more than cruising on
  would, each step of it charged ω_stop by the stop term far from the line:
  docs/reward.md#the-braking-basis), against the style's SUMO `decel`;
- the same with b_c itself left to GIRL: `comfort_over_b_c_linear` at each b_k of the braking basis
  (its column is `throttle`'s plus `braking_over_<b_k>`'s: J is linear in ϕ), the simplex's scale-free
  residual at each b_k (does the residual pick the style's own `decel`?);
- for the split (the normal style): which rows of J carry its residual r = J_r w_r + J_s ω_s (each
  row's share of ‖r‖², and each term's part of r along r), and the residual ‖r‖ / ‖J_r w_r‖ over a grid
  of fixed rule weights.

    python bench/reward_residual.py [--work /tmp/reward_styles] [--seed 0]

Writes bench/reward_residual.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import scipy.optimize

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.reward_round_trip import run_stamp  # noqa: E402
from bench.reward_test_roads import STYLES  # noqa: E402
from sumo_net.build import STYLE_PRESETS  # noqa: E402

HERE = Path(__file__).resolve().parent
RULES = ("overspeed_linear", "anticipation_linear")
SETS = {
    "stop + comfort + linear rules (committed)": ("stop", "comfort", *RULES),
    "stop + braking_over_2_5 + linear rules": ("stop", "braking_over_2_5", *RULES),
    "stop + throttle + braking_over_2_5 + linear rules": (
        "stop",
        "throttle",
        "braking_over_2_5",
        *RULES,
    ),
    "stop + hard_braking + linear rules": ("stop", "hard_braking", *RULES),
    "stop + comfort_over_b_c + linear rules": ("stop", "comfort_over_b_c", *RULES),
    "stop + comfort_over_b_c_linear + linear rules": ("stop", "comfort_over_b_c_linear", *RULES),
}
"""The simplex candidates, by name."""
SPLIT_SET = ("stop", "throttle", "braking_over_2_5", *RULES)
"""The split of bench/reward_roads.md ("The split with the braking hinge"): rules stop, the hinges."""
RULE_GRID = {"overspeed_linear": (1.0, 2.0, 10.0, 30.0), "anticipation_linear": (10.0, 100.0, 500.0)}
"""The fixed rule weights tried (stop 1)."""
SUMO_DECEL_MS2 = {style: float(STYLE_PRESETS[style][0]["decel"]) for style in STYLE_PRESETS}
"""Each style preset's SUMO `decel` (sumo_net/build.py's shipped types), what its drivers brake at."""


def style_jacobian(style: str, seed: int, work: Path, terms: tuple[str, ...]) -> np.ndarray:
    """(17, q) J of `terms` at the MLP θ_E of `style`'s demonstrations (made under `work` if missing)."""
    from apprentice.config import scenario_folders
    from bench.expert_family import TRAIN_FAMILY
    from irl.demos.dataset import DemoSet
    from irl.demos.generate import DemoSpec, generate_demos
    from irl.expert_fit import fit_expert
    from irl.girl import jacobian
    from irl.girl_inputs import GIRL_GAMMA, girl_inputs
    from irl.policy_io import ExpertClass

    path = work / f"demos_{style}_{seed}.csv"
    if not path.is_file():
        roads = [str(f) for f in scenario_folders(TRAIN_FAMILY, workers=1)]
        generate_demos(DemoSpec(style, 150, 30, (25.0, 70.0), seed, roads), 1, path, [__file__])
    demos = DemoSet.load(path)
    expert = fit_expert(demos, "good", policy_class=ExpertClass("mlp")).policy
    inputs = girl_inputs(demos, expert, terms, "demos")
    return jacobian(inputs.scores, inputs.features, GIRL_GAMMA, inputs.mask, groups=inputs.groups)


def braking_level(weights: dict[str, float]) -> float:
    """b* (m/s²) = argmin_b (Σ_i ω_i f_i(b) + ω_stop / 2) / b over 0.05–12 m/s², f_i(b) = −ϕ_i(a = −b)
    of the terms that read only a (the module docstring); nan when braking costs nothing."""
    from irl.reward_config import DEFAULT_REWARD_CONFIG
    from irl.reward_terms import TERMS, State

    b = np.linspace(0.05, 12.0, 2391)
    cost = np.full_like(b, weights["stop"] / 2)
    for name, weight in weights.items():
        if TERMS[name].reads == ("a",):
            cost -= weight * TERMS[name].value(State(a=-b), DEFAULT_REWARD_CONFIG)
    if np.allclose(cost, cost[0]):
        return float("nan")
    return float(b[np.argmin(cost / b)])


def simplex_rows(style: str, jac: np.ndarray, terms: tuple[str, ...]) -> list[dict]:
    """Per candidate of `SETS`: GIRL's simplex ω, its scale-free residual and its optimum's b*."""
    from irl.girl import simplex_weights

    rows = []
    for name, names in SETS.items():
        columns = jac[:, [terms.index(t) for t in names]]
        units = columns / np.linalg.norm(columns, axis=0)
        kept = np.ones(len(names), bool)
        weights = dict(zip(names, simplex_weights(columns, kept), strict=True))
        residual = float(np.linalg.norm(units @ simplex_weights(units, kept)))
        rows.append({
            "style": style, "candidate": name, "residual": residual,
            "b_star_ms2": braking_level(weights), "sumo_decel_ms2": SUMO_DECEL_MS2[style],
            "weights": " · ".join(f"{t} {w:.4f}" for t, w in weights.items()),
        })  # fmt: skip
    return rows


def b_c_rows(style: str, jac: np.ndarray, terms: tuple[str, ...]) -> dict:
    """The simplex's scale-free residual of stop · throttle + braking_over_<b_k> · the rules, per b_k."""
    from irl.girl import simplex_weights
    from irl.reward_terms import BRAKING_BASIS_MS2, basis_name

    row = {"style": style, "sumo_decel_ms2": SUMO_DECEL_MS2[style]}
    for b_k in BRAKING_BASIS_MS2:
        comfort = jac[:, terms.index("throttle")] + jac[:, terms.index(basis_name(b_k))]
        columns = np.column_stack([jac[:, terms.index("stop")], comfort, *(jac[:, terms.index(t)]
                                   for t in RULES)])  # fmt: skip
        units = columns / np.linalg.norm(columns, axis=0)
        row[f"residual at b_c {b_k:g}"] = float(
            np.linalg.norm(units @ simplex_weights(units, np.ones(4, bool)))
        )
    return row


def split_solution(columns: np.ndarray, fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(w, r, residual): the split's weights (rules fixed where `fixed` is finite, the rest by NNLS),
    its residual vector r = J w (d,) and ‖r‖ / ‖J_r w_r‖ (irl.girl.recover_split)."""
    is_rule = np.isfinite(fixed)
    weights = np.where(is_rule, fixed, 0.0)
    target = -(columns[:, is_rule] @ fixed[is_rule])
    weights[~is_rule] = scipy.optimize.nnls(columns[:, ~is_rule], target)[0]
    r = columns @ weights
    return weights, r, float(np.linalg.norm(r) / np.linalg.norm(target))


def split_tables(jac: np.ndarray, terms: tuple[str, ...]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The split's residual by row and by term at rules (stop 1, hinges 10), and over `RULE_GRID`."""
    columns = jac[:, [terms.index(t) for t in SPLIT_SET]]
    fixed = np.array([{"stop": 1.0, **dict.fromkeys(RULES, 10.0)}.get(t, np.nan) for t in SPLIT_SET])
    weights, r, residual = split_solution(columns, fixed)
    share = r**2 / (r @ r)
    along = {t: float(r @ columns[:, i] * weights[i] / (r @ r)) for i, t in enumerate(SPLIT_SET)}
    rows = pd.DataFrame({"row of θ": np.arange(len(r)), "share of ‖r‖²": share})
    rows = rows.sort_values("share of ‖r‖²", ascending=False).head(6)
    rows.attrs["note"] = (f"residual {residual:.3f}; each term's part of r along r (they sum to 1): "
                          + ", ".join(f"{t} {v:+.3f}" for t, v in along.items()))  # fmt: skip
    grid = []
    pairs = [(o, a) for o in RULE_GRID["overspeed_linear"] for a in RULE_GRID["anticipation_linear"]]
    for over, ahead in [*pairs, (np.nan, np.nan)]:  # nan: that hinge is a style term too
        fixed = np.array([{"stop": 1.0, RULES[0]: over, RULES[1]: ahead}.get(t, np.nan)
                          for t in SPLIT_SET])  # fmt: skip
        w, _, res = split_solution(columns, fixed)
        b_star = braking_level(dict(zip(SPLIT_SET, w, strict=True)))
        grid.append({"overspeed_linear": over, "anticipation_linear": ahead, "residual": res,
                     "b_star_ms2": b_star, "throttle": w[1], "braking_over_2_5": w[2]})  # fmt: skip
    return rows, pd.DataFrame(grid)


def main() -> None:
    from apprentice.report.blocks import markdown_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("/tmp/reward_styles"))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    stamp = run_stamp()
    args.work.mkdir(parents=True, exist_ok=True)
    from irl.reward_terms import BRAKING_BASIS_MS2, basis_name

    basis = tuple(basis_name(b_k) for b_k in BRAKING_BASIS_MS2)
    terms = tuple(dict.fromkeys(t for names in (*SETS.values(), SPLIT_SET, basis) for t in names))
    rows, scan, split = [], [], None
    for style in STYLES:
        jac = style_jacobian(style, args.seed, args.work, terms)
        rows += simplex_rows(style, jac, terms)
        scan.append(b_c_rows(style, jac, terms))
        if style == "normal":
            split = split_tables(jac, terms)
    text = [
        "# Where GIRL's residual and the optimum's braking come from",
        "",
        f"`python bench/reward_residual.py --seed {args.seed} --work {args.work}` (started {stamp}). "
        + " ".join(__doc__.split(chr(10) + chr(10))[1].split()),
        "",
        markdown_table(pd.DataFrame(rows), digits=3),
        "",
        "b_c left to GIRL: the scale-free residual of stop · comfort_over_b_c_linear at b_c · the "
        "linear rules, for b_c on the braking basis (the smallest picks GIRL's b_c):",
        "",
        markdown_table(pd.DataFrame(scan), digits=4),
        "",
        f"The split ({' · '.join(SPLIT_SET)}; rules stop 1, hinges 10), normal style: the six rows "
        "of J (of θ's 17) that carry most of its residual r = J_r w_r + J_s ω_s; "
        + split[0].attrs["note"]
        + ".",
        "",
        markdown_table(split[0], digits=3),
        "",
        "The split's residual over the fixed rule weights (stop 1; the style weights on that scale; "
        "nan: that hinge left to GIRL as a style term):",
        "",
        markdown_table(split[1], digits=3),
        "",
    ]
    (HERE / "reward_residual.md").write_text("\n".join(text))


if __name__ == "__main__":
    main()
