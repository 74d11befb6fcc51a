"""`apprentice irl features --plot out.png`: the reward features drawn as the paper's Fig. 2.

Panels per feature set (one row each): (a) ϕ1 over distance to the stop line and speed, a filled
contour map with a colour bar; (b) ϕ2 over speed at a 60 km/h limit; (c) ϕ3 over acceleration.
km/h appear only on the axes; the features are computed in SI units (`irl.reward_features`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from irl.reward_features import DEFAULT_CONFIG, FEATURE_SETS, RewardConfig, features_of_state
from sumo_net.files import save_figure
from sumo_net.ranges import KMH

PLOT_LIMIT = 60.0 * KMH
"""Speed limit (m/s) of panel (b): the paper's 60 km/h road."""


def plot_features(out: str | Path, feature_sets: Sequence[str], config: RewardConfig) -> Path:
    """Draw Fig. 2 for each of `feature_sets` (one row each) into the PNG `out`, written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    fig, axes = plt.subplots(len(feature_sets), 3, figsize=(16, 4.6 * len(feature_sets)), squeeze=False)
    for (ax_stop, ax_speed, ax_comfort), name in zip(axes, feature_sets, strict=True):
        _stop_panel(fig, ax_stop, name, config)
        _speed_panel(ax_speed, name, config)
        _comfort_panel(ax_comfort, name, config)
    fig.tight_layout()
    return save_figure(fig, out)


def _stop_panel(fig, ax, name: str, c: RewardConfig) -> None:
    """(a) ϕ1 over (d_stop, v): filled contours, three labelled levels, μ marked."""
    d = np.linspace(0.0, max(50.0, c.d_star + 4.0 * c.sigma_d), 301)  # m
    v = np.linspace(0.0, max(30.0 * KMH, c.v_star + 4.0 * c.sigma_v), 241)  # m/s
    grid_d, grid_v = np.meshgrid(d, v)
    zeros = np.zeros_like(grid_v)
    stop = features_of_state(name, grid_v, zeros, grid_d, zeros + PLOT_LIMIT, c)[0]
    filled = ax.contourf(grid_d, grid_v / KMH, stop, levels=np.linspace(-1.0, 0.0, 21))
    levels = [-0.9, -0.5, -0.1]
    lines = ax.contour(grid_d, grid_v / KMH, stop, levels=levels, colors="white", linestyles="solid")
    ax.clabel(lines, fmt="%.1f", fontsize=8)
    fig.colorbar(filled, ax=ax, label="ϕ1 (stop)")
    label = f"μ = ({c.v_star / KMH:g} km/h, {c.d_star:g} m)"
    ax.plot(c.d_star, c.v_star / KMH, "r*", ms=14, clip_on=False, zorder=5, label=label)
    ax.set(
        xlabel="distance to the stop line d_stop (m)",
        ylabel="speed v (km/h)",
        title=f"{name}: (a) ϕ1, stop (σ_v {c.sigma_v:g} m/s, σ_d {c.sigma_d:g} m)",
    )
    ax.legend(loc="upper right")


def _speed_panel(ax, name: str, c: RewardConfig) -> None:
    """(b) ϕ2 over v at a 60 km/h limit."""
    v = np.linspace(0.0, 100.0 * KMH, 401)  # m/s
    zeros = np.zeros_like(v)
    ax.plot(v / KMH, features_of_state(name, v, zeros, zeros, zeros + PLOT_LIMIT, c)[1])
    ax.axvline(PLOT_LIMIT / KMH, color="k", ls="--", lw=1.0, label=f"limit {PLOT_LIMIT / KMH:g} km/h")
    unit = "m/s" if name == "paper" else "dimensionless"
    ax.set(
        xlabel="speed v (km/h)",
        ylabel=f"ϕ2 (speed, {unit})",
        title=f"{name}: (b) ϕ2, speed at a {PLOT_LIMIT / KMH:g} km/h limit",
    )
    ax.legend(loc="lower left")
    ax.grid(alpha=0.3)


def _comfort_panel(ax, name: str, c: RewardConfig) -> None:
    """(c) ϕ3 over a from −1 g to +1 g, the comfort limit marked."""
    a = np.linspace(-c.g, c.g, 401)  # m/s²
    zeros = np.zeros_like(a)
    ax.plot(a, features_of_state(name, zeros, a, zeros, zeros + PLOT_LIMIT, c)[2])
    limit = c.comfort_g * c.g
    ax.axvline(limit, color="k", ls="--", lw=1.0, label=f"±{c.comfort_g:g} g")
    ax.axvline(-limit, color="k", ls="--", lw=1.0)
    unit = "m/s²" if name == "paper" else "dimensionless"
    ax.set(
        xlabel="acceleration a (m/s²)", ylabel=f"ϕ3 (comfort, {unit})", title=f"{name}: (c) ϕ3, comfort"
    )
    ax.legend(loc="lower center")
    ax.grid(alpha=0.3)


def _features(args: argparse.Namespace) -> None:
    config = DEFAULT_CONFIG if args.config is None else RewardConfig.from_file(args.config)
    sets = FEATURE_SETS if args.feature_set == "both" else (args.feature_set,)
    print(f"reward config: {', '.join(f'{k} {v:g}' for k, v in config.as_dict().items())}")
    print(f"plot: {plot_features(args.plot, sets, config)}")


def add_command(irl_commands) -> None:
    """Register `features` on the `irl` command's sub-parsers."""
    features = irl_commands.add_parser("features", help="draw the reward features (the paper's Fig. 2)")
    features.add_argument("--plot", type=Path, required=True, help="PNG to write")
    features.add_argument(
        "--feature-set", choices=[*FEATURE_SETS, "both"], default="both",
        help="which reward features to draw (default: both, one row each)",
    )  # fmt: skip
    features.add_argument(
        "--config", type=Path, help="reward config (JSON or TOML, RewardConfig fields)"
    )
    features.set_defaults(run=_features)
