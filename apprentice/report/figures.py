"""Training curves in the style of the paper's Fig. 3: REINFORCE's gradient and return, DDPG's critic
loss and return."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from sumo_net import files


def save_figure(fig, out: Path) -> Path:
    """Lay the figure out and write it atomically (`sumo_net.files.save_figure`)."""
    fig.tight_layout()
    return files.save_figure(fig, out)


def reinforce_curves(log: pd.DataFrame, out: Path) -> Path:
    """Fig. 3(a, b): the gradient norm and the mean return per REINFORCE iteration."""
    fig, (ax_g, ax_r) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax_g.plot(log["iteration"], log["gradient_norm"], color="tab:blue")
    ax_g.set(xlabel="iteration", ylabel="‖∇θ J‖", title="(a) gradient of REINFORCE", yscale="log")
    ax_r.plot(log["iteration"], log["mean_return"], color="tab:green", label="mean return (50 episodes)")
    ax_r.set(xlabel="iteration", ylabel="discounted return", title="(b) reward of REINFORCE")
    ax_r.legend(loc="lower right")
    return save_figure(fig, out)


def ddpg_curves(log: pd.DataFrame, out: Path) -> Path:
    """Fig. 3(c, d): the critic loss and the return per DDPG episode (training and greedy)."""
    fig, (ax_l, ax_r) = plt.subplots(1, 2, figsize=(10, 3.8))
    ax_l.plot(log["episode"], log["critic_loss"], color="tab:red")
    ax_l.set(xlabel="episode", ylabel="critic loss (MSE)", title="(c) critic loss of DDPG", yscale="log")
    ax_r.plot(log["episode"], log["return"], color="tab:gray", alpha=0.7, label="training (noisy)")
    ax_r.plot(log["episode"], log["greedy_return"], color="tab:green", label="greedy, from 60 km/h")
    ax_r.set(xlabel="episode", ylabel="discounted return", title="(d) reward of DDPG")
    ax_r.legend(loc="lower right")
    return save_figure(fig, out)
