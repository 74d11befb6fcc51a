"""Where the optimum's time to stop parts from its style's drivers: the time to `--mark` m before the
line, from there to 3 m, and from 3 m to rest, medians over the unseen cases of
`bench/reward_test_roads.py` (the optimum of one style's split reward, that style's SUMO drivers).

    python bench/approach_phases.py [--style normal] [--seed 0] [--mark 80] [--work DIR]
        [--features stop_linear,...] [--rules stop_linear=1,...]

The reward is by default the per-style split of bench/reward_test_roads.md (`stop_linear` 1, the linear
hinges 2, GIRL on `comfort_over_b_c_linear`, the style's measured constants); `--features` and `--rules`
as bench/reward_test_roads.py's. Prints the medians.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.reward_terms import optimum_drives, unseen_cases  # noqa: E402
from bench.reward_test_roads import parse_rules, style_drives, style_reward  # noqa: E402
from bench.rule_weights import FEATURES, SPLIT_RULES  # noqa: E402

REST_MARK_M = 3.0
"""d_stop (m) that splits the braking from the last creep to rest."""


def phases(trajectory, mark: float) -> tuple[float, float, float]:
    """Seconds from the start to d_stop ≤ `mark` m, from there to ≤ 3 m, and from there to the end."""
    from sumo_net.metrics import column

    t, d = column(trajectory, "t"), column(trajectory, "d_stop")
    t = t - t[0]
    at_mark, at_rest_mark = t[np.argmax(d <= mark)], t[np.argmax(d <= REST_MARK_M)]
    return at_mark, at_rest_mark - at_mark, t[-1] - at_rest_mark


def main() -> None:
    from irl.reward_fit import GirlSettings
    from sumo_net.rollout import RolloutPool

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--style", default="normal")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--mark", type=float, default=80.0, help="d_stop (m) where the approach starts")
    parser.add_argument("--work", type=Path, default=Path("/tmp/reward_test_roads"))
    parser.add_argument("--features", default=",".join(FEATURES))
    parser.add_argument("--rules", default=",".join(f"{k}={w:g}" for k, w in SPLIT_RULES.items()))
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    rules = parse_rules(args.rules)
    settings = GirlSettings(args.features.split(","), "demos", rules=rules, constants="demos")
    cases = unseen_cases(6, 1)
    drivers = np.array([phases(t, args.mark) for t in style_drives(cases, args.style)])
    with RolloutPool(1) as pool:
        reward, _ = style_reward(args.style, args.seed, settings, args.work, pool)
        optimum = np.array([phases(t, args.mark) for t in optimum_drives(reward, cases, pool)])
    mark, rest = f"{args.mark:g} m", f"{REST_MARK_M:g} m"
    print(f"{args.style}, seed {args.seed}, {len(cases)} cases: medians (s) of the time to {mark} | "
          f"{mark} to {rest} | {rest} to rest")  # fmt: skip
    print("drivers         ", np.round(np.median(drivers, axis=0), 2))
    print("optimum         ", np.round(np.median(optimum, axis=0), 2))
    print("optimum − driver", np.round(np.median(optimum - drivers, axis=0), 2))


if __name__ == "__main__":
    main()
