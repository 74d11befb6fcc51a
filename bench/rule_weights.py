"""The split's fixed rule weight, chosen by a stated rule on the training roads: the smallest w of
`--weights` at which the optimum of one style's reward holds k·v_lim and the stop.

The split between rules and style (docs/reward.md#the-split-between-rules-and-style) fixes the rule
terms' weights: `stop_linear` at 1, `overspeed_linear` and `anticipation_linear` both at w; GIRL's NNLS
recovers the style term's weight beside them. For each w: the style's GIRL reward from its 150 SUMO
demonstrations on the 12 training roads of configs/family.toml (its constants measured from them,
`irl.demo_constants`; as `bench/reward_test_roads.py`), its exact optimum (`agent.planner.plan`) driven
on the same 12 roads from the fair starts of 30–90 km/h. The rule: every case stopped (no sign run, no
timeout) and the median cruise/limit at most k (to 3 decimals: the hinge binds); not tuned on the test
roads, and one w for every style.

    python bench/rule_weights.py [--style normal] [--seed 0] [--weights 1 2 5 10] [--workers 1]
        [--headway]

`--headway` adds the third rule hinge, `stop_headway_linear` (docs/reward.md#the-approachs-headway), at
the same w.

Writes bench/rule_weights.md (with `--headway`, bench/rule_weights_headway.md).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.expert_family import TRAIN_FAMILY  # noqa: E402
from bench.multi_intent import head_commit  # noqa: E402
from bench.reward_terms import fair_cases, optimum_drives  # noqa: E402
from bench.reward_test_roads import per_case, style_reward  # noqa: E402

HERE = Path(__file__).resolve().parent
FEATURES = ("stop_linear", "comfort_over_b_c_linear", "overspeed_linear", "anticipation_linear")
"""The style bench's split set: the rule terms and the one style term."""


HEADWAY = "stop_headway_linear"
"""The approach's rule hinge that `--headway` adds (docs/reward.md#the-approachs-headway)."""


def split_rules(w: float, headway: bool = False) -> dict[str, float]:
    """The split's fixed rule weights: the stop at 1, both speed rules (and the headway hinge when
    `headway`) at `w`."""
    rules = {"stop_linear": 1.0, "overspeed_linear": w, "anticipation_linear": w}
    return {**rules, HEADWAY: w} if headway else rules


SPLIT_RULES = split_rules(2.0)
"""The rules this bench chose (w = 2, bench/rule_weights.md), as bench/reward_test_roads.py's --rules."""


def weight_row(w: float, args, cases: list, pool) -> dict:
    """GIRL's split reward at rule weight `w` and its optimum's medians on the training cases."""
    from irl.reward_fit import GirlSettings

    rules = split_rules(w, args.headway)
    features = (*FEATURES, HEADWAY) if args.headway else FEATURES
    settings = GirlSettings(features, "demos", rules=rules, constants="demos")
    reward, residual = style_reward(args.style, args.seed, settings, args.work, pool)
    trajectories = optimum_drives(reward, cases, pool)
    medians = per_case(trajectories).median()
    k = reward.config.cruise_share
    stopped = sum(t.outcome == "stopped" for t in trajectories)
    return {
        "w": w,
        "weights": " · ".join(f"{t} {x:.3f}" for t, x in zip(reward.terms, reward.weights, strict=True)),
        "residual": residual,
        "k": k,
        "d_star_m": reward.config.d_star,
        **{f"optimum_{name}": value for name, value in medians.items()},
        "stopped": f"{stopped}/{len(trajectories)}",
        "holds": bool(stopped == len(trajectories) and round(medians["cruise_ratio"], 3) <= round(k, 3)),
    }


def main() -> None:
    from apprentice.report.blocks import markdown_table
    from sumo_net.rollout import RolloutPool

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--style", default="normal")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--weights", type=float, nargs="+", default=[1.0, 2.0, 5.0, 10.0])
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--headway", action="store_true", help=f"add {HEADWAY} at w")
    parser.add_argument("--work", type=Path, default=Path("/tmp/reward_test_roads"))
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    cases = fair_cases(TRAIN_FAMILY, args.workers)
    with RolloutPool(args.workers) as pool:
        rows = [weight_row(w, args, cases, pool) for w in args.weights]
    chosen = next((row["w"] for row in rows if row["holds"]), None)
    commit = head_commit()
    extra = " and " + HEADWAY if args.headway else ""
    command = " ".join(["python bench/rule_weights.py", *sys.argv[1:]])
    lines = [
        "# The split's rule weight, chosen on the training roads",
        "",
        f"`{command}` (commit {commit}, {time.strftime('%Y-%m-%d')}, 2 cores shared with other work). "
        f"The {args.style} style, seed {args.seed}: rules stop_linear 1, overspeed_linear and "
        f"anticipation_linear{extra} w; GIRL's NNLS on comfort_over_b_c_linear, the constants from "
        f"the demonstrations; its optimum on the {len(cases)} fair cases of the 12 training roads. "
        "holds: every case stopped and the median cruise/limit ≤ k.",
        "",
        markdown_table(pd.DataFrame(rows), digits=3),
        "",
        f"The smallest w that holds: {chosen}.",
        "",
    ]
    name = "rule_weights_headway.md" if args.headway else "rule_weights.md"
    (HERE / name).write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
