"""Loading any trained policy by its file: `.npz` linear-Gaussian (expert, REINFORCE), `.pt` DDPG."""

from __future__ import annotations

from pathlib import Path

from sumo_net.errors import InputError
from sumo_net.rollout import Policy


def load_policy(path: str | Path) -> Policy:
    """The deterministic policy stored at `path` (the mean action of a Gaussian one)."""
    path = Path(path)
    if path.suffix == ".npz":
        from irl.policy import LinearGaussianPolicy

        return LinearGaussianPolicy.load(path).greedy()
    if path.suffix == ".pt":
        from agent.actor import DDPGPolicy

        return DDPGPolicy.load(path)
    raise InputError(f"{path}: unknown policy file type (expected .npz or .pt)")
