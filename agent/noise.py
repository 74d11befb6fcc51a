"""DDPG's exploration noise: Gaussian noise on the pedal with a per-step decaying scale (Algorithm 1).

Algorithm 1 of the paper acts with a_t = clip(N(μ(s_t), σ), −1, 1) and multiplies σ by a decay after
every learning step. An optional floor (ours, 0 by default: Algorithm 1) keeps σ from decaying below
it, so the actor's own episodes still explore late in training. `GaussianPedalNoise` is that noise,
one definition for `agent.ddpg` and for the Stable-Baselines3 comparison (`bench/sb3_compare.py` wraps
it in SB3's `ActionNoise`). It holds only σ and its floor: the caller passes the numpy generator, so
the draws stay in the caller's seeded stream and the checkpoint holds the generator's state beside
`state_dict()`.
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
    """Pedal noise ε ~ N(0, σ²), σ = max(σ₀ · decay^k, floor) after k learning steps (Algorithm 1's
    schedule, floor 0)."""

    std: float
    """The current σ (pedal units, [-1, 1] = full brake to full throttle); σ₀ when constructed."""
    decay: float = 0.999
    """Factor on σ per learning step (`decay_step`)."""
    side: str = "both"
    """`both`: pedal = μ + ε; `throttle`: the noise never brakes harder than the actor,
    pedal = max(μ + ε, min(μ, 0))."""
    floor: float = 0.0
    """The least σ the decay reaches (pedal units, 0 ≤ floor ≤ σ₀); 0: Algorithm 1's decay to nothing."""

    def __post_init__(self) -> None:
        if self.side not in NOISE_SIDES:
            raise InputError(f"noise side must be one of {', '.join(NOISE_SIDES)}, got {self.side!r}")
        self.std, self.floor = float(self.std), float(self.floor)
        if not 0.0 <= self.floor <= self.std:
            raise InputError(f"noise floor must lie in [0, σ₀ = {self.std:g}], got {self.floor:g}")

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
        """σ ← max(σ · decay, floor): Algorithm 1 decays the noise once per step after learning has
        started; at floor 0 this is σ · decay exactly."""
        self.std = max(self.std * self.decay, self.floor)

    def state_dict(self) -> dict[str, Any]:
        """What a checkpoint needs to continue the schedule (the generator is the caller's)."""
        return {"std": self.std, "floor": self.floor}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore `state_dict`'s σ and floor."""
        self.std, self.floor = float(state["std"]), float(state["floor"])
