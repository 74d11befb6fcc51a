"""The trained DDPG actor μ(φ(s)) as a policy: numpy inference, no torch at import.

Rollout workers unpickle a `DDPGPolicy` with every work item; keeping torch out of this module's imports
spares each worker torch's ≈ 1.3 s import (the evaluation batch's 2-worker speed-up depends on it).
Torch is imported only to read or write the `.pt` file.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agent.ddpg_inputs import DDPGInputs, inputs_named
from irl.mlp_forward import Layers, mlp_forward, mlp_forward_batch
from irl.policy_features import DEFAULT_POLICY_FEATURES, FeatureBatching, PolicyFeatureConfig
from sumo_net.errors import InputError
from sumo_net.files import atomic_write


def actor_forward(layers: Layers, phi: list[float] | np.ndarray) -> float:
    """μ(x) in numpy for one state: ReLU layers, tanh at the end; x (k,) → pedal in [-1, 1]."""
    return mlp_forward(layers, phi, squash=True)


def actor_forward_batch(layers: Layers, phi: np.ndarray) -> np.ndarray:
    """μ(x) for a batch (M, k) → (M,), each row exactly `actor_forward`'s."""
    return mlp_forward_batch(layers, phi, squash=True)


POLICY_FORMAT = "apprentice-drive ddpg policy"


@dataclass(frozen=True, eq=False)
class DDPGPolicy(FeatureBatching):
    """The trained actor μ(x(s)) as a picklable policy for rollout workers: numpy, no torch per step;
    x(s) is φ(s) or φ with the rules' inputs (`inputs`, `agent.ddpg_inputs`).

    `sumo_net.Policy`: `policy(obs, rng) -> pedal` (deterministic: `rng` is unused).
    """

    weights: tuple[np.ndarray, ...]
    """Per layer (out, in) float64: the first (h1, k) for k inputs, the last (1, h_last)."""
    biases: tuple[np.ndarray, ...]
    """Per layer (out,) float64."""
    features: PolicyFeatureConfig = DEFAULT_POLICY_FEATURES
    """The constants of φ(s) the actor was trained with."""
    info: dict[str, Any] = field(default_factory=dict)
    """How it was trained (config, reward, episodes), saved with it."""
    inputs: str = "policy"
    """Its input map's name (`agent.ddpg_inputs.INPUTS`, `DDPGConfig.inputs`)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "_layers", list(zip(self.weights, self.biases, strict=True)))
        object.__setattr__(self, "_inputs", DDPGInputs(self.inputs, self.features))

    def __call__(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> float:
        return actor_forward(self._layers, self._inputs.single(obs))

    @property
    def batch_features(self) -> Callable[[np.ndarray], np.ndarray]:
        """The input map `act_features` takes: φ's (shared with other policies of φ) or x(s)'s."""
        return self._inputs.batch_map

    def act_features(
        self, phi: np.ndarray, rngs: Sequence[np.random.Generator] | None = None
    ) -> np.ndarray:
        """Pedals (M,) from a batch's inputs x (M, k); row i equals `self(obs[i])` bit for bit."""
        return actor_forward_batch(self._layers, phi)

    @staticmethod
    def from_layers(
        layers: Layers, info: dict[str, Any] | None = None, inputs: str = "policy"
    ) -> DDPGPolicy:
        """A copy (float64) of an actor's layers (`agent.ddpg.linear_layers` of a torch actor) on
        the input map `inputs`."""
        return DDPGPolicy(
            weights=tuple(w.astype(np.float64) for w, _ in layers),
            biases=tuple(b.astype(np.float64) for _, b in layers),
            info=info or {},
            inputs=inputs,
        )

    def save(self, path: str | Path) -> None:
        """Write the weights as plain tensors, the input names, the feature constants and `info` to a
        `.pt` atomically."""
        import torch

        data = {
            "format": POLICY_FORMAT,
            "feature_names": list(self._inputs.names),
            "features": self.features.as_dict(),
            "weights": [torch.from_numpy(w) for w in self.weights],
            "biases": [torch.from_numpy(b) for b in self.biases],
            "info": json.dumps(self.info, default=str),
        }
        atomic_write(path, lambda f: torch.save(data, f), binary=True)

    @staticmethod
    def load(path: str | Path) -> DDPGPolicy:
        """Read a `save`d policy; a missing or unreadable file raises `InputError` (one line)."""
        import torch

        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: no such DDPG policy file")
        try:
            data = torch.load(path, map_location="cpu", weights_only=True)
            if not isinstance(data, dict) or data.get("format") != POLICY_FORMAT:
                raise ValueError("no DDPG policy inside")
            inputs = inputs_named(data["feature_names"])
            weights = tuple(w.numpy().astype(np.float64) for w in data["weights"])
            biases = tuple(b.numpy().astype(np.float64) for b in data["biases"])
            sizes = [len(data["feature_names"])] + [len(b) for b in biases]
            shapes = list(zip(sizes[1:], sizes[:-1], strict=True))
            if [w.shape for w in weights] != shapes or sizes[-1] != 1:
                raise ValueError(f"layer shapes do not chain from {sizes[0]} inputs to 1 pedal")
            features = PolicyFeatureConfig.from_dict(data["features"])
            return DDPGPolicy(weights, biases, features, json.loads(data["info"]), inputs)
        except Exception as error:  # torch.load raises many types for a bad file; all mean the same here
            message = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise InputError(f"{path}: not a DDPG policy file ({message})") from None
