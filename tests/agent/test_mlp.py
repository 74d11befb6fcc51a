"""agent/mlp.py and `agent.ddpg.Learner.update`: the hand-written passes and Adam step give, bit for
bit, what the plain autograd update (modules, `backward()`, `torch.optim.Adam(fused=True).step()`)
gives, so the faster update leaves every DDPG result unchanged."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from torch import nn

from agent.ddpg import DDPGConfig, Learner, ReplayMemory
from agent.mlp import FusedAdam, backward, forward, layer_views, mlp


class AutogradLearner:
    """DDPG's update as autograd computes it: eqs. 7–8 and the soft target update, on modules."""

    def __init__(self, learner: Learner, config: DDPGConfig) -> None:
        self.actor, self.critic = copy.deepcopy(learner.actor), copy.deepcopy(learner.critic)
        self.actor_target = copy.deepcopy(learner.actor_target)
        self.critic_target = copy.deepcopy(learner.critic_target)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), config.actor_lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), config.critic_lr, fused=True)
        self.tau = config.tau

    def update(self, batch: list[torch.Tensor]) -> float:
        obs, action, reward, next_obs, discount = batch
        with torch.no_grad():
            next_q = self.critic_target(torch.cat([next_obs, self.actor_target(next_obs)], dim=1))
            target = reward + discount * next_q
        critic_loss = nn.functional.mse_loss(self.critic(torch.cat([obs, action], dim=1)), target)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()
        actor_loss = -self.critic(torch.cat([obs, self.actor(obs)], dim=1)).mean()
        self.actor_opt.zero_grad()
        actor_loss.backward()
        self.actor_opt.step()
        with torch.no_grad():
            for net, target_net in ((self.actor, self.actor_target), (self.critic, self.critic_target)):
                for p, p_target in zip(net.parameters(), target_net.parameters(), strict=True):
                    p_target.lerp_(p, self.tau)
        return critic_loss.item()


@pytest.fixture(autouse=True)
def one_torch_thread():
    """One thread, as training runs (`DDPGConfig.torch_threads`): threads only slow 64-wide layers."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _random_memory(size: int, seed: int) -> ReplayMemory:
    memory = ReplayMemory(size)
    rng = np.random.default_rng(seed)
    for name in memory.COLUMNS:
        column = getattr(memory, name)
        column[:] = rng.standard_normal(column.shape).astype(np.float32)
    memory.size = size
    return memory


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
    memory, rng = _random_memory(500, seed=1), np.random.default_rng(2)
    for k in range(300):
        batch = memory.sample(rng, batch_size)
        assert ours.update(batch) == reference.update(batch), k
    state = {
        name: getattr(reference, name).state_dict()
        for name in ("actor", "critic", "actor_target", "critic_target", "actor_opt", "critic_opt")
    }
    _assert_same_state(ours.state_dict(), state)


def test_update_continues_bit_identically_after_load_state_dict():
    config = DDPGConfig(seed=2)
    first, memory, rng = Learner(config), _random_memory(300, seed=3), np.random.default_rng(4)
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
