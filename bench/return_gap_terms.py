"""DDPG's return gap to the optimum split by reward term, from `bench/reward_roads.py`'s evaluation.

For each run folder (one `bench/reward_roads.py` has evaluated: `<run>/evaluation-family`), on the seen
cases both DDPG and the optimum drove: the mean of ω_i Σ_k γ^k ϕ_i(s_k) per term i (`irl.reward.Reward
.feature_returns` at GIRL's γ, the terms of the return `reward_roads.py` compares) for DDPG minus the
optimum's, their sum, and the gap relative to the optimum's return, as `reward_roads.py` reports it;
then the seen cases that carry most of it. It reads the saved trajectories only (seconds, no SUMO).

    python bench/return_gap_terms.py runs/family_rules [runs/other …] [--cases 8]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from apprentice.evaluation.results import load_metrics  # noqa: E402
from apprentice.report.blocks import markdown_table  # noqa: E402
from bench.reward_roads import OUT, saved_trajectories  # noqa: E402
from irl.reward import Reward  # noqa: E402
from irl.reward_fit import girl_gamma  # noqa: E402


def term_returns(
    reward: Reward, gamma: float, out: Path, seen: pd.DataFrame, policy: str
) -> pd.DataFrame:
    """Each seen case's ω_i Σγ^k ϕ_i per term (rows: case ids, columns: the reward's terms) of
    `policy` in the run's family evaluation `out`, from its saved states (`reward_roads.girl_returns`'
    sum split by term)."""
    values = {
        case_id: reward.weights * reward.feature_returns(trajectory, gamma)
        for case_id, trajectory in saved_trajectories(out, seen, policy)
    }
    return pd.DataFrame(values, index=list(reward.terms)).T


def gap_lines(folder: Path, cases: int) -> list[str]:
    """The run's gap by term (DDPG − optimum, mean over the seen cases both drove), its worst cases."""
    reward, gamma = Reward.from_girl(folder / "girl.json"), girl_gamma(folder / "girl.json")
    out = folder / OUT
    metrics = load_metrics(out / "metrics.csv")
    seen = metrics[metrics["family"] == "seen"]
    ddpg, best = (term_returns(reward, gamma, out, seen, policy) for policy in ("ddpg", "optimum"))
    both = ddpg.index.intersection(best.index)
    gap = ddpg.loc[both] - best.loc[both]
    gap["total"] = gap.sum(axis=1)
    relative = -gap["total"].mean() / abs(best.loc[both].sum(axis=1).mean())
    terms = " · ".join(f"{name} {value:+.4f}" for name, value in gap.mean().items())
    worst = gap.sort_values("total").head(cases).round(4)
    table = markdown_table(worst.reset_index(names="case"))
    return [f"### {folder}", "", f"{len(both)} seen cases; DDPG − optimum: {terms}; "
            f"DDPG {100 * relative:.2f} % below the optimum.", "", table, ""]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="run folders bench/reward_roads.py evaluated")
    parser.add_argument("--cases", type=int, default=8, help="worst seen cases shown per run")
    args = parser.parse_args()
    for folder in args.runs:
        print("\n".join(gap_lines(folder, args.cases)))


if __name__ == "__main__":
    main()
