"""DDPG's exploration noise: Gaussian noise on the pedal with a per-step decaying scale (Algorithm 1).

Algorithm 1 of the paper acts with a_t = clip(N(μ(s_t), σ), −1, 1) and multiplies σ by a decay after
every learning step. `GaussianPedalNoise` is that noise, one definition for `agent.ddpg` and for the
Stable-Baselines3 comparison (`bench/sb3_compare.py` wraps it in SB3's `ActionNoise`). It holds only σ:
the caller passes the numpy generator, so the draws stay in the caller's seeded stream and the
checkpoint holds the generator's state beside `state_dict()`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sumo_net.errors import InputError

NOISE_SIDES = ("both", "throttle")
"""Where the noise acts: `both` pedal directions, or only towards `throttle` (see `sample`)."""


@dataclass
class GaussianPedalNoise:
    """Pedal noise ε ~ N(0, σ²), σ = σ₀ · decay^k after k learning steps (Algorithm 1's schedule)."""

    std: float
    """The current σ (pedal units, [-1, 1] = full brake to full throttle); σ₀ when constructed."""
    decay: float = 0.999
    """Factor on σ per learning step (`decay_step`)."""
    side: str = "both"
    """`both`: pedal = μ + ε; `throttle`: the noise never brakes harder than the actor,
    pedal = max(μ + ε, min(μ, 0))."""

    def __post_init__(self) -> None:
        if self.side not in NOISE_SIDES:
            raise InputError(f"noise side must be one of {', '.join(NOISE_SIDES)}, got {self.side!r}")
        self.std = float(self.std)

    def offset(self, rng: np.random.Generator) -> float:
        """One draw ε = σ z, z ~ N(0, 1) from `rng` (one standard normal per call)."""
        return self.std * float(rng.standard_normal())

    def sample(self, mean: float, rng: np.random.Generator) -> float:
        """The noisy pedal for the actor's μ = `mean`: μ + ε (`side` applied), clipped to [-1, 1]."""
        pedal = mean + self.offset(rng)
        if self.side == "throttle":
            pedal = max(pedal, min(mean, 0.0))
        return min(1.0, max(-1.0, pedal))

    def decay_step(self) -> None:
        """σ ← σ · decay: Algorithm 1 decays the noise once per step after learning has started."""
        self.std *= self.decay

    def state_dict(self) -> dict[str, Any]:
        """What a checkpoint needs to continue the schedule (the generator is the caller's)."""
        return {"std": self.std}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.std = float(state["std"])
