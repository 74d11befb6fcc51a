"""DDPG's network inputs x(s): the 9 policy features φ(s), or φ with the quantities of the map's rules.

φ (`irl.policy_features`) is built so that a linear policy can imitate SUMO's IDM; it has the kinematic
deceleration to the stop line but not the one to the next lower limit, where the optimum of a reward
with `anticipation_linear` (docs/reward.md#the-registry-of-reward-terms) brakes at b_c once v reaches
√(v_next² + 2 b_c d_next). `inputs = "policy+limit"` (`DDPGConfig.inputs`) appends the deceleration that
rule is written in; `policy+rules` also the speed's share of the limit and the distance to the stop line
(`RULE_NAMES`, `_rules`):

    limit_deceleration = min((v² − v_next²)₊ / (2 max(d_next, 0.1 m)) / g, 2)   (g)
    speed_share        = v / v_lim                                              (1 at the limit)
    stop_distance      = min(d_stop, 300 m) / 100 m

limit_deceleration is 0 unless the next limit is lower (v_next < v_lim) and v above it, capped as φ's
stop deceleration (`PolicyFeatureConfig.deceleration_cap`); stop_distance
is the MLP expert's `d_stop_scaled` (`irl.mlp_policy.OBSERVED`). Each input is dimensionless
and bounded. The single-state path (plain floats, the training's hot loop) and the batch path (numpy)
run one formula of exact IEEE operations, so a batched episode equals the single one bit for bit.

Neither set is `make train`'s: on configs/family_rules.toml `policy+limit` drives 100 / 100 % of seed
0's seen / unseen cases but 4.0 % below the optimum's return (φ alone: 98.6 / 98.6 %, 3.1 %), and
`policy+rules` 8.1 % below it (bench/reward_roads.md, "DDPG on the inputs of the rules").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from irl.mlp_policy import CAP, OBSERVED
from irl.policy_features import (
    DEFAULT_POLICY_FEATURES,
    LEAST_GAP,
    NAMES,
    BatchFeatures,
    PolicyFeatureConfig,
    batch_state_features,
    single_state_features,
)
from sumo_net.dynamics import G

RULE_NAMES = ("limit_deceleration", "speed_share", "stop_distance")
"""The inputs appended to φ by `policy+rules` (by `policy+limit` the first), in order (`_rules`)."""

INPUTS = {"policy": NAMES, "policy+limit": NAMES + RULE_NAMES[:1], "policy+rules": NAMES + RULE_NAMES}
"""`DDPGConfig.inputs`'s values → the names of the network's inputs, in order."""

STOP_SCALE = {name: scale for name, _, scale in OBSERVED}["d_stop"]
"""Length scale (m) of `stop_distance`: the MLP expert's, whose `d_stop_scaled` it is."""

Value = float | np.ndarray
"""A float (the single-state path) or an array (n,) (the batch path)."""


def _rules(
    v: Value,
    d_stop: Value,
    v_lim: Value,
    v_lim_next: Value,
    d_lim_next: Value,
    cap: float,
    minimum: Callable,
    maximum: Callable,
) -> list:
    """The `RULE_NAMES` inputs as a list, for floats or arrays (n,) (SI units in: m/s, m; dimensionless
    out); `cap` (g) bounds `limit_deceleration`; `minimum`, `maximum` are min / max or np.minimum /
    np.maximum. The lower-limit test multiplies by 1 or 0 (exact)."""
    closing = maximum(v * v - v_lim_next * v_lim_next, 0.0) * (v_lim_next < v_lim)
    return [
        minimum(closing / (2.0 * maximum(d_lim_next, LEAST_GAP)) / G, cap),
        v / v_lim,
        minimum(d_stop, CAP) / STOP_SCALE,
    ]


@dataclass(frozen=True)
class DDPGInputs:
    """The input map of a DDPG network: `single(obs)` for one observation (6,) in plain floats,
    `self(obs)` for a batch (M, 6) → (M, width), each row exactly `single`'s. Equal values share one
    computation a step in the vector env (`sumo_net.vector_rollout`)."""

    name: str = "policy"
    """A key of `INPUTS`."""
    features: PolicyFeatureConfig = DEFAULT_POLICY_FEATURES
    """The constants of φ (`irl.policy_features`)."""

    @property
    def names(self) -> tuple[str, ...]:
        """The network's input names, in order (`INPUTS`)."""
        return INPUTS[self.name]

    @property
    def width(self) -> int:
        """The actor's input size (the critic's is this plus the pedal)."""
        return len(self.names)

    def single(self, obs: np.ndarray | list[float]) -> list[float]:
        """x(s) of one observation in `sumo_net.OBS_FIELDS` order, plain floats."""
        phi = single_state_features(obs, self.features)
        if self.name == "policy":
            return phi
        v, _, d_stop, v_lim, v_lim_next, d_lim_next = (float(x) for x in obs[:6])
        cap = self.features.deceleration_cap
        rules = _rules(v, d_stop, v_lim, v_lim_next, d_lim_next, cap, min, max)
        return phi + rules[: self.width - len(NAMES)]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """x(s) (M, width) of observations (M, 6)."""
        phi = batch_state_features(obs, self.features)
        if self.name == "policy":
            return phi
        v, _, d_stop, v_lim, v_lim_next, d_lim_next = np.asarray(obs, dtype=np.float64).T[:6]
        cap = self.features.deceleration_cap
        rules = _rules(v, d_stop, v_lim, v_lim_next, d_lim_next, cap, np.minimum, np.maximum)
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
