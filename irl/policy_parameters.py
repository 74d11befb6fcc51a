"""Which of the expert's parameters GIRL and REINFORCE move: `last_layer` or `all`.

GIRL's Jacobian and REINFORCE's gradient are over a parameter vector θ of the policy. For the linear
class there is one layer, θ itself, and both names mean it. For the MLP class, `last_layer` is the
output layer's (w, b) (`MLPGaussianPolicy.theta`, the hidden layer as learned policy features) and `all`
every weight and bias of the network (`MLPGaussianPolicy.all_parameters`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from irl.mlp_policy import MLPGaussianPolicy
from irl.policy_io import GaussianPolicy
from sumo_net.errors import InputError

PARAMETER_SETS = ("last_layer", "all")


@dataclass(frozen=True)
class PolicyParameters:
    """The parameter set `which` of a policy: read it, set it, and its per-step scores."""

    which: str = "last_layer"

    def __post_init__(self) -> None:
        if self.which not in PARAMETER_SETS:
            raise InputError(
                f"parameters must be one of {', '.join(PARAMETER_SETS)}, got {self.which!r}"
            )

    def _all(self, policy: GaussianPolicy) -> bool:
        return self.which == "all" and isinstance(policy, MLPGaussianPolicy)

    def of(self, policy: GaussianPolicy) -> np.ndarray:
        """(d,) the parameters of `policy` in this set."""
        return policy.all_parameters if self._all(policy) else policy.theta

    def set(self, policy: GaussianPolicy, vector: np.ndarray) -> GaussianPolicy:
        """`policy` with this set's parameters replaced by `vector` (d,)."""
        return policy.with_all_parameters(vector) if self._all(policy) else policy.with_theta(vector)

    def scores(self, policy: GaussianPolicy, rows) -> np.ndarray:
        """(n, d) ∇ log π(pedal | s) over this set, σ fixed, of each row of `rows` (the state columns
        and `pedal`)."""
        return policy.all_scores(rows) if self._all(policy) else policy.scores(rows)


LAST_LAYER = PolicyParameters()
"""The default: an MLP's last layer (the linear class's θ)."""
