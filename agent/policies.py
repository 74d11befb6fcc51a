"""Loading any trained policy by its file: `.npz` Gaussian (expert, REINFORCE), `.pt` DDPG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sumo_net.errors import InputError
from sumo_net.rollout import Policy


def load_policy(path: str | Path) -> Policy:
    """The deterministic policy stored at `path` (the mean action of a Gaussian one).

    Parameters that are not finite numbers are refused (`InputError`): such a policy would drive
    with NaN pedals.
    """
    path = Path(path)
    if path.suffix == ".npz":
        from irl.policy_io import load_gaussian_policy

        return load_gaussian_policy(path).greedy()
    if path.suffix == ".pt":
        from agent.actor import DDPGPolicy

        policy = DDPGPolicy.load(path)
        if not all(np.isfinite(array).all() for array in (*policy.weights, *policy.biases)):
            raise InputError(f"{path}: the DDPG policy's weights are not all finite numbers")
        return policy
    raise InputError(f"{path}: unknown policy file type (expected .npz or .pt)")
