"""What one episode is: a `Case` (road, start speed, seed), the seeds it gives the env and the
policy, and the `Policy` that drives it (one env at a time: `sumo_net.rollout`; many at once:
`sumo_net.vector_rollout`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True)
class Case:
    """One episode to run: a scenario (folder or .sumocfg; None = the default road), a start, a seed."""

    initial_speed: float
    """Initial speed (m/s)."""
    seed: int
    scenario: str | None = None

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class Policy(Protocol):
    """A picklable policy: observation (`sumo_net.OBS_FIELDS`) and a noise generator → pedal."""

    def __call__(self, obs: np.ndarray, rng: np.random.Generator) -> float: ...


def case_seeds(case: Case) -> tuple[int, np.random.Generator]:
    """The env's reset seed and the policy's generator for a case: independent streams of its seed."""
    env_seq, policy_seq = np.random.SeedSequence(case.seed).spawn(2)
    return int(env_seq.generate_state(1)[0]), np.random.default_rng(policy_seq)
