"""DDPG's small MLPs: their construction, and their forward and backward passes and Adam step by hand.

Why by hand: DDPG updates after every env step on a minibatch of 64 (`agent.ddpg.Learner`), and for
64-wide layers an update costs torch's per-call overhead (module calls, autograd's graph, the
optimiser's Python around its kernel), not arithmetic. These functions call the kernels autograd and
`torch.optim.Adam(fused=True)` call, with the same operands in the same order, so the results are bit
for bit those of the autograd path (tests/agent/test_mlp.py checks it against a plain autograd update):

    forward, layer k:   h_k = relu(h_{k−1} W_kᵀ + b_k)        (no relu on the last layer)
    backward, layer k:  ∂W_k = (∂h_k)ᵀ h_{k−1},  ∂b_k = Σ_batch ∂h_k,
                        ∂h_{k−1} = (∂h_k W_k) ⊙ [h_{k−1} > 0]
"""

from __future__ import annotations

import itertools

import torch
from torch import nn

Layer = tuple[torch.Tensor, torch.Tensor, torch.Tensor]
"""One linear layer's (W (out, in), Wᵀ (in, out), b (out,)): detached views of its parameters, so
that they follow the optimiser's in-place steps and record no autograd graph."""


def mlp(sizes: list[int], squash: bool) -> nn.Sequential:
    """Linear layers of these sizes with ReLU between them (and tanh after the last when `squash`).

    The last layer starts at U(±3e-3) (Lillicrap et al. 2016, sec. 7): μ ≈ 0 (coasting) and Q ≈ 0.
    """
    layers: list[nn.Module] = []
    for fan_in, fan_out in itertools.pairwise(sizes):
        layers += [nn.Linear(fan_in, fan_out), nn.ReLU()]
    layers.pop()
    nn.init.uniform_(layers[-1].weight, -3e-3, 3e-3)
    nn.init.uniform_(layers[-1].bias, -3e-3, 3e-3)
    if squash:
        layers.append(nn.Tanh())
    return nn.Sequential(*layers)


def layer_views(network: nn.Sequential) -> list[Layer]:
    """The (W, Wᵀ, b) views of a `mlp`'s linear layers, in order."""
    linear = [m for m in network if isinstance(m, nn.Linear)]
    return [(m.weight.detach(), m.weight.detach().t(), m.bias.detach()) for m in linear]


def forward(layers: list[Layer], x: torch.Tensor) -> list[torch.Tensor]:
    """The activations [x (N, in), h_1, …, out (N, out)] (out before any squash): `nn.Linear`'s
    addmm(b, x, Wᵀ) and ReLU; `backward` needs them all."""
    activations = [x]
    last = len(layers) - 1
    for k, (_, w_t, b) in enumerate(layers):
        x = torch.addmm(b, x, w_t)
        if k != last:
            x = x.relu_()  # in place: backward needs only the output
        activations.append(x)
    return activations


def backward(
    layers: list[Layer],
    activations: list[torch.Tensor],
    grad: torch.Tensor,
    params: bool = True,
    input_grad: bool = False,
) -> tuple[list[torch.Tensor], torch.Tensor | None]:
    """Gradients from ∂out = `grad` (N, out): [∂W_1, ∂b_1, …] in `parameters()` order (if `params`)
    and ∂x (N, in) (if `input_grad`), as autograd's AddmmBackward and ReluBackward compute them."""
    grads: list[torch.Tensor] = []
    for k in range(len(layers) - 1, -1, -1):
        w = layers[k][0]
        if params:
            grads += [grad.sum(0), grad.t().mm(activations[k])]
        if k == 0 and not input_grad:
            return grads[::-1], None
        grad = grad.mm(w)
        if k > 0:
            grad = torch.ops.aten.threshold_backward.default(grad, activations[k], 0)
    return grads[::-1], grad


class FusedAdam:
    """`torch.optim.Adam(fused=True).step()` on gradients passed in, the state kept in the optimiser.

    The optimiser stays the owner of the moments and step counts (its `state_dict` is what checkpoints
    hold); this calls the same `torch._fused_adam_` kernel without `step()`'s per-call Python
    (grouping, hooks, profiling, reading `.grad`). Call `bind` again after the optimiser's
    `load_state_dict`, which replaces its state tensors.
    """

    def __init__(self, optimiser: torch.optim.Adam) -> None:
        (group,) = optimiser.param_groups
        if not group["fused"] or group["amsgrad"] or group["weight_decay"] or group["maximize"]:
            raise ValueError("FusedAdam takes a fused Adam without amsgrad, weight decay or maximize")
        self.optimiser = optimiser
        self.params = [p.detach() for p in group["params"]]
        self.bind()

    def bind(self) -> None:
        """Take the optimiser's state tensors, creating them as Adam's first step would.

        Every parameter's step count is the same number, so all share one tensor (the first's) and a
        step increments it once: `torch._foreach_add_` on six 0-d tensors costs more than the kernel.
        """
        group = self.optimiser.param_groups[0]
        self.hyper = {
            "lr": group["lr"], "beta1": group["betas"][0], "beta2": group["betas"][1],
            "weight_decay": 0.0, "eps": group["eps"], "amsgrad": False, "maximize": False,
        }  # fmt: skip
        states = [self.optimiser.state[p] for p in group["params"]]
        for state, p in zip(states, group["params"], strict=True):
            if not state:
                state["step"] = torch.zeros((), dtype=torch.float32)
                state["exp_avg"] = torch.zeros_like(p, memory_format=torch.preserve_format)
                state["exp_avg_sq"] = torch.zeros_like(p, memory_format=torch.preserve_format)
        self.step_count = states[0]["step"]
        if any(not torch.equal(state["step"], self.step_count) for state in states):
            raise ValueError("FusedAdam needs the same step count for every parameter")
        for state in states:
            state["step"] = self.step_count
        self.exp_avgs = [state["exp_avg"] for state in states]
        self.exp_avg_sqs = [state["exp_avg_sq"] for state in states]

    def step(self, grads: list[torch.Tensor]) -> None:
        """One Adam step of every parameter with these gradients (in `parameters()` order)."""
        self.step_count += 1
        steps = [self.step_count] * len(self.params)
        torch._fused_adam_(self.params, grads, self.exp_avgs, self.exp_avg_sqs, [], steps, **self.hyper)
