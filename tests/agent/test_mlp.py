"""agent/mlp.py and `agent.ddpg.Learner.update`: the hand-written passes and Adam step give, bit for
bit, what the plain autograd update (`bench.ddpg_speed.AutogradLearner`: modules, `backward()`,
`torch.optim.Adam(fused=True).step()`) gives, so the faster update leaves every DDPG result unchanged."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from agent.ddpg import DDPGConfig, Learner
from agent.mlp import FusedAdam, backward, forward, layer_views, mlp
from bench.ddpg_speed import AutogradLearner, random_memory

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _assert_same_state(ours: dict, reference: dict) -> None:
    for name, network in reference.items():
        if "opt" in name:
            for p, state in network["state"].items():
                for key, value in state.items():
                    assert torch.equal(ours[name]["state"][p][key], value), (name, p, key)
        else:
            for key, value in network.items():
                assert torch.equal(ours[name][key], value), (name, key)


@pytest.mark.parametrize(("hidden", "batch_size"), [((64, 64), 64), ((16, 8, 4), 48)])
def test_update_is_bit_identical_to_autograd(hidden, batch_size):
    config = DDPGConfig(hidden=hidden, batch_size=batch_size, seed=5)
    ours = Learner(config)
    reference = AutogradLearner(ours, config)
    memory, rng = random_memory(500, seed=1), np.random.default_rng(2)
    for k in range(300):
        batch = memory.sample(rng, batch_size)
        assert ours.update(batch) == reference.update(batch), k
    _assert_same_state(ours.state_dict(), reference.state_dict())


def test_update_continues_bit_identically_after_load_state_dict():
    config = DDPGConfig(seed=2)
    first, memory, rng = Learner(config), random_memory(300, seed=3), np.random.default_rng(4)
    for _ in range(20):
        first.update(memory.sample(rng, 64))
    second = Learner(config)
    second.load_state_dict(copy.deepcopy(first.state_dict()))
    for _ in range(20):
        batch = memory.sample(rng, 64)
        assert first.update(batch) == second.update(batch)
    _assert_same_state(second.state_dict(), first.state_dict())


def test_forward_backward_match_autograd_on_one_network():
    torch.manual_seed(0)
    network = mlp([9, 32, 32, 1], squash=False)
    x = torch.randn(40, 9, requires_grad=True)
    grad_out = torch.randn(40, 1)
    network(x).backward(grad_out)
    layers = layer_views(network)
    activations = forward(layers, x.detach())
    assert torch.equal(activations[-1], network(x).detach())
    grads, grad_x = backward(layers, activations, grad_out, input_grad=True)
    for g, p in zip(grads, network.parameters(), strict=True):
        assert torch.equal(g, p.grad)
    assert torch.equal(grad_x, x.grad)
    assert backward(layers, activations, grad_out, params=False, input_grad=True)[0] == []


def test_fused_adam_refuses_what_it_does_not_do():
    network = mlp([9, 4, 1], squash=False)
    with pytest.raises(ValueError, match="fused"):
        FusedAdam(torch.optim.Adam(network.parameters(), 1e-3))
    with pytest.raises(ValueError, match="fused"):
        FusedAdam(torch.optim.Adam(network.parameters(), 1e-3, fused=True, weight_decay=0.1))
