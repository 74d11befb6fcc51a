"""DDPG's network inputs x(s): the 9 policy features φ(s), or φ with the quantities of the map's rules.

φ (`irl.policy_features`) is built so that a linear policy can imitate SUMO's IDM; it has the kinematic
deceleration to the stop line but not the one to the next lower limit, where the optimum of a reward
with `anticipation_linear` brakes at b_c once v reaches √(v_next² + 2 b_c d_next)
(docs/reward.md#anticipation-of-a-lower-limit-ahead). `inputs = "policy+rules"` (`DDPGConfig.inputs`)
appends the inputs that rule is written in (`RULE_NAMES`, `_rules`):

    limit_deceleration = min((v² − v_next²)₊ / (2 max(d_next, 0.1 m)) / g, 2)   (g)
    speed_share        = v / v_lim                                              (1 at the limit)
    stop_distance      = min(d_stop, 300 m) / 100 m

limit_deceleration is 0 unless the next limit is lower (v_next < v_lim), and 0 below it.

(the last as the MLP expert's `d_stop_scaled`, `irl.mlp_policy.OBSERVED`). Each input is dimensionless
and bounded. The single-state path (plain floats, the training's hot loop) and the batch path (numpy)
run one formula of exact IEEE operations, so a batched episode equals the single one bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from irl.mlp_policy import CAP
from irl.policy_features import (
    DEFAULT_POLICY_FEATURES,
    NAMES,
    BatchFeatures,
    PolicyFeatureConfig,
    batch_state_features,
    single_state_features,
)
from sumo_net.dynamics import G

RULE_NAMES = ("limit_deceleration", "speed_share", "stop_distance")
"""The inputs appended to φ by `policy+rules`, in order (`_rules`)."""

INPUTS = {"policy": NAMES, "policy+limit": NAMES + RULE_NAMES[:1], "policy+rules": NAMES + RULE_NAMES}
"""`DDPGConfig.inputs`'s values → the names of the network's inputs, in order."""

DECELERATION_CAP = 2.0
"""Cap (g) of `limit_deceleration`, as φ's stop deceleration is capped (`PolicyFeatureConfig`)."""
LIMIT_GAP = 0.1
"""Least distance (m) to the next limit in `limit_deceleration` (as φ's limit term's)."""
STOP_SCALE = 100.0
"""Length scale (m) of `stop_distance`."""


def _rules(v, d_stop, v_lim, v_lim_next, d_lim_next, minimum, maximum, where) -> list:
    """The `RULE_NAMES` inputs as a list, for floats or arrays (SI units in, dimensionless out)."""
    closing = where(v_lim_next < v_lim, maximum(v * v - v_lim_next * v_lim_next, 0.0), 0.0)
    return [
        minimum(closing / (2.0 * maximum(d_lim_next, LIMIT_GAP)) / G, DECELERATION_CAP),
        v / v_lim,
        minimum(d_stop, CAP) / STOP_SCALE,
    ]


def _pick(condition: bool, if_true: float, if_false: float) -> float:
    """`numpy.where` for one float."""
    return if_true if condition else if_false


@dataclass(frozen=True)
class DDPGInputs:
    """The input map of a DDPG network: `single(obs)` for one observation (6,) in plain floats,
    `self(obs)` for a batch (M, 6) → (M, width), each row exactly `single`'s. Equal values share one
    computation a step in the vector env (`sumo_net.vector_rollout`)."""

    name: str = "policy"
    """A key of `INPUTS`."""
    features: PolicyFeatureConfig = DEFAULT_POLICY_FEATURES

    @property
    def names(self) -> tuple[str, ...]:
        return INPUTS[self.name]

    @property
    def width(self) -> int:
        """The actor's input size (the critic's is this plus the pedal)."""
        return len(self.names)

    def single(self, obs) -> list[float]:
        """x(s) of one observation in `sumo_net.OBS_FIELDS` order, plain floats."""
        phi = single_state_features(obs, self.features)
        if self.name == "policy":
            return phi
        v, _, d_stop, v_lim, v_lim_next, d_lim_next = (float(x) for x in obs[:6])
        rules = _rules(v, d_stop, v_lim, v_lim_next, d_lim_next, min, max, _pick)
        return phi + rules[: self.width - len(NAMES)]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """x(s) (M, width) of observations (M, 6)."""
        phi = batch_state_features(obs, self.features)
        if self.name == "policy":
            return phi
        v, _, d_stop, v_lim, v_lim_next, d_lim_next = np.asarray(obs, dtype=np.float64).T[:6]
        rules = _rules(v, d_stop, v_lim, v_lim_next, d_lim_next, np.minimum, np.maximum, np.where)
        return np.column_stack([phi, *rules[: self.width - len(NAMES)]])

    @property
    def batch_map(self) -> BatchFeatures | DDPGInputs:
        """The batch map a policy of these inputs offers the vector env: φ's own for `policy` (shared
        with every other policy of φ), else this."""
        return BatchFeatures(self.features) if self.name == "policy" else self


DEFAULT_INPUTS = DDPGInputs()
"""φ(s) alone, `DDPGConfig.inputs`'s default."""


def inputs_named(names: tuple[str, ...] | list[str]) -> str:
    """The `INPUTS` key of a saved network's input names; ValueError if none matches."""
    for key, known in INPUTS.items():
        if tuple(names) == known:
            return key
    raise ValueError(f"policy inputs {tuple(names)} are none of DDPG's ({', '.join(INPUTS)})")
