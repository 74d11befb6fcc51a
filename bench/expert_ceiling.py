"""How well can any policy of the observation fit the SUMO demonstrator, against our linear expert?

The maximum-likelihood expert is linear in the 9 policy features (`irl.policy_features`). On a family
of roads its R² falls well below the shipped road's. This study separates the two possible causes:

- the observation does not carry what the demonstrator reacts to (its drawn accel, headway, speed factor
  and stop gap are hidden, and so is the limit after the next one): then no function of the observation
  fits much better;
- the linear class is too narrow: then a flexible function of the same observation fits far better.

It fits, on the same good episodes and the same 80/20 split by episode: the linear expert (the fit
configs/shipped.toml makes, scored on the held-out episodes), a linear fit per road (its own θ on each
road, in sample: the best any one θ can do on that road), and a small MLP (2 × 128 tanh, Adam) on the
observation and the 9 features. It reports held-out R², and the linear fit's squared error by driving
regime.
Writes bench/expert_ceiling.md.

    apprentice train demos --config configs/family.toml     # runs/family/demos.csv
    python bench/expert_ceiling.py --demos runs/family/demos.csv [--demos runs/shipped/demos.csv]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

HERE = Path(__file__).resolve().parent
OBS_COLUMNS = ("v", "d_stop", "v_lim", "v_lim_next", "d_lim_next")
OBS_SCALES = (20.0, 100.0, 20.0, 20.0, 100.0)
"""Scales (m/s, m) that bring the MLP's raw inputs to order one; distances are capped at 300 m first."""


def _r2(actions: np.ndarray, mean: np.ndarray) -> float:
    return float(1.0 - np.mean((actions - mean) ** 2) / np.var(actions))


def _held_out(rows: pd.DataFrame, seed: int) -> np.ndarray:
    """(n,) True for the rows of a random fifth of the episodes."""
    episodes = rows["episode"].unique()
    test = np.random.default_rng(seed).choice(episodes, len(episodes) // 5, replace=False)
    return rows["episode"].isin(test).to_numpy()


def _linear(phi: np.ndarray, actions: np.ndarray, train: np.ndarray) -> np.ndarray:
    """The expert's fit (`irl.expert_fit.fit_linear_gaussian`, censored at ±1) on `train`; its mean."""
    from irl.expert_fit import fit_linear_gaussian

    return phi @ fit_linear_gaussian(phi[train], actions[train], clip=(-1.0, 1.0)).theta


def _mlp(inputs: np.ndarray, actions: np.ndarray, train: np.ndarray, seed: int) -> np.ndarray:
    """A 2 × 128 tanh MLP fitted by Adam on mean squared error (3000 minibatches of 1024); its mean."""
    import torch

    torch.manual_seed(seed)
    x = torch.tensor(inputs, dtype=torch.float32)
    y = torch.tensor(actions, dtype=torch.float32)[:, None]
    net = torch.nn.Sequential(
        torch.nn.Linear(x.shape[1], 128),
        torch.nn.Tanh(),
        torch.nn.Linear(128, 128),
        torch.nn.Tanh(),
        torch.nn.Linear(128, 1),
    )
    optimiser = torch.optim.Adam(net.parameters(), 3e-3)
    x_train, y_train = x[torch.tensor(train)], y[torch.tensor(train)]
    generator = torch.Generator().manual_seed(seed)
    for _ in range(3000):
        batch = torch.randint(0, len(x_train), (1024,), generator=generator)
        loss = torch.mean((net(x_train[batch]) - y_train[batch]) ** 2)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    with torch.no_grad():
        return net(x).numpy()[:, 0]


def _regimes(rows: pd.DataFrame) -> np.ndarray:
    """(n,) each row's driving regime (first match): near the stop, a lower limit ahead, a higher one
    ahead, over the limit, well below it, else cruising."""
    drop = (rows["v_lim_next"] < rows["v_lim"]) & (rows["d_lim_next"] < 150.0)
    rise = (rows["v_lim_next"] > rows["v_lim"]) & (rows["d_lim_next"] < 150.0)
    conditions = [
        rows["d_stop"] < 5.0,
        rows["d_stop"] < 60.0,
        drop,
        rise,
        rows["v"] > 1.02 * rows["v_lim"],
        rows["v"] < 0.9 * rows["v_lim"],
    ]
    names = ["last 5 m", "stop in 5–60 m", "lower limit ahead", "higher limit ahead", "over", "below"]
    return np.select(conditions, names, "cruise")


def study(path: Path, seed: int) -> tuple[dict, pd.DataFrame]:
    """One demonstration file's row of the R² table and its linear error by regime."""
    from irl.demos.dataset import DemoSet
    from irl.policy_features import features_from_rows

    rows = DemoSet.load(path).rows
    rows = rows[rows["label"] == "good"].reset_index(drop=True)
    phi, actions = features_from_rows(rows), rows["pedal"].to_numpy()
    test = _held_out(rows, seed)
    linear = _linear(phi, actions, ~test)
    raw = np.column_stack([np.minimum(rows[c].to_numpy(), 300.0) for c in OBS_COLUMNS])
    mlp = _mlp(np.column_stack([raw / OBS_SCALES, phi]), actions, ~test, seed)
    own = [
        _r2(actions[m], _linear(phi[m], actions[m], np.ones(m.sum(), bool)))
        for m in (rows["road"].to_numpy() == r for r in sorted(rows["road"].unique()))
    ]
    table = {
        "demonstrations": str(path),
        "roads": len(own),
        "episodes": int(rows["episode"].nunique()),
        "linear R², held out": _r2(actions[test], linear[test]),
        "linear R² per road, own θ (min–max)": f"{min(own):.3f}–{max(own):.3f}",
        "MLP R², held out": _r2(actions[test], mlp[test]),
    }
    errors = pd.DataFrame(
        {"regime": _regimes(rows), "linear": (actions - linear) ** 2, "MLP": (actions - mlp) ** 2}
    )
    by_regime = errors.groupby("regime").agg(
        rows=("linear", "size"), linear=("linear", "sum"), MLP=("MLP", "sum")
    )
    by_regime[["linear", "MLP"]] /= float(np.sum((actions - actions.mean()) ** 2))
    return table, by_regime.reset_index()


def main() -> None:
    from apprentice.report.blocks import markdown_table

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", type=Path, action="append", required=True)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    command = "python bench/expert_ceiling.py " + " ".join(f"--demos {p}" for p in args.demos)
    results = [study(path, args.seed) for path in args.demos]
    lines = [
        "# The expert's fit against a flexible fit of the same observation",
        "",
        f"`{command}`",
        f"(good episodes; held out: a fifth of the episodes, seed {args.seed}):",
        "",
        markdown_table(pd.DataFrame([r[0] for r in results]), digits=3),
    ]
    for path, (_, by_regime) in zip(args.demos, results, strict=True):
        lines += [
            "",
            f"Squared error by regime, `{path}`, as a share of the pedal's total variance "
            "(in sample and held out together):",
            "",
            markdown_table(by_regime, digits=3),
        ]
    (HERE / "expert_ceiling.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
