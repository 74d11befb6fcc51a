"""DDPG's fast update: `agent.ddpg_update.reference_update` by hand, on torch's private ops.

This module is the one place that calls private torch ops (`torch._fused_adam_`, `torch.ops.aten.*`);
`agent.ddpg_update` switches to it (`DDPGConfig.update = "fast"`) only where `fast_path_works`.

Why by hand: DDPG updates once or more per env step on a minibatch of 64 (`agent.ddpg_update.Learner`),
and for 64-wide layers an update costs torch's per-call overhead (module calls, autograd's graph, the
optimiser's Python around its kernel), not arithmetic. These functions call the kernels autograd and
`torch.optim.Adam(fused=True)` call, with the same operands in the same order, so the results are bit
for bit those of the reference (tests/agent/test_mlp.py checks it):

    forward, layer k:   h_k = relu(h_{k−1} W_kᵀ + b_k)        (no relu on the last layer)
    backward, layer k:  ∂W_k = (∂h_k)ᵀ h_{k−1},  ∂b_k = Σ_batch ∂h_k,
                        ∂h_{k−1} = (∂h_k W_k) ⊙ [h_{k−1} > 0]
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import nn

if TYPE_CHECKING:
    from agent.ddpg_update import Learner

Layer = tuple[torch.Tensor, torch.Tensor, torch.Tensor]
"""One linear layer's (W (out, in), Wᵀ (in, out), b (out,)): detached views of its parameters, so
that they follow the optimiser's in-place steps and record no autograd graph."""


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


MEAN = 1
"""ATen's code of the "mean" reduction (`torch.nn._reduction.get_enum("mean")`)."""


class FastUpdate:
    """`reference_update` of a `Learner` on views of its parameters, its optimisers' state kept."""

    def __init__(self, learner: Learner) -> None:
        names = ("actor", *learner.critics, "actor_target", *(f"{n}_target" for n in learner.critics))
        self.layers = {name: layer_views(getattr(learner, name)) for name in names}
        self.actor_adam = FusedAdam(learner.actor_opt)
        self.critic_adams = [FusedAdam(getattr(learner, f"{n}_opt")) for n in learner.critics]
        self.learner, self.critics = learner, learner.critics
        self.online, self.targets, self.tau = learner.online, learner.targets, learner.tau
        self.actor_loss_grad = -torch.ones(()).expand(learner.batch_size, 1) / learner.batch_size
        """∂(−mean Q)/∂Q: autograd's NegBackward then MeanBackward, −1 expanded and divided by N."""
        self.one = torch.ones(())
        """∂L/∂L, the root gradient autograd starts the critic's backward pass from."""

    def bind(self) -> None:
        """Take the optimisers' state again (after their `load_state_dict`)."""
        for adam in (self.actor_adam, *self.critic_adams):
            adam.bind()

    def __call__(self, batch: list[torch.Tensor]) -> float:
        """A step of each critic (eq. 7), then (on the `policy_delay`-th) one actor step (eq. 8) and a
        soft target update; returns the loss L (the critics' mean).

        The gradients are autograd's: ∂L/∂Q by `mse_loss_backward`, the actor's ∂(−Q_1(s, μ(s)))/∂θ
        through the first critic's input column of the pedal and tanh's backward (no critic
        gradients). The target's ã and min over two critics are `Learner.smoothed` and
        `torch.minimum`, as in the reference.
        """
        obs, action, reward, next_obs, discount = batch
        next_action = torch.tanh(forward(self.layers["actor_target"], next_obs)[-1])
        next_input = torch.cat([next_obs, self.learner.smoothed(next_action)], dim=1)
        next_q = forward(self.layers["critic_target"], next_input)[-1]
        if len(self.critics) == 2:
            next_q = torch.minimum(next_q, forward(self.layers["critic2_target"], next_input)[-1])
        target = reward + discount * next_q
        losses, critic_input = [], torch.cat([obs, action], dim=1)
        for name, adam in zip(self.critics, self.critic_adams, strict=True):
            activations = forward(self.layers[name], critic_input)
            q = activations[-1]
            losses.append(torch.ops.aten.mse_loss.default(q, target, MEAN).item())  # `F.mse_loss`
            grad_q = torch.ops.aten.mse_loss_backward.default(self.one, q, target, MEAN)
            adam.step(backward(self.layers[name], activations, grad_q)[0])
        if self.learner.actor_turn():
            self._actor_step(obs)
            torch._foreach_lerp_(self.targets, self.online, self.tau)
        return sum(losses) / len(losses)

    def _actor_step(self, obs: torch.Tensor) -> None:
        """Eq. 8's step: descent on −mean Q_1(s, μ(s)) through the first critic."""
        actor, critic = self.layers["actor"], self.layers["critic"]
        actor_activations = forward(actor, obs)
        pedal = torch.tanh(actor_activations[-1])
        activations = forward(critic, torch.cat([obs, pedal], dim=1))
        _, grad_in = backward(critic, activations, self.actor_loss_grad, params=False, input_grad=True)
        grad_pedal = torch.ops.aten.tanh_backward.default(grad_in[:, -1:], pedal)
        self.actor_adam.step(backward(actor, actor_activations, grad_pedal)[0])
