"""agent/ddpg_fast.py against agent/ddpg_update.py: the hand-written passes and Adam step give, bit for
bit, what the readable autograd update (`reference_update`: modules, `backward()`,
`torch.optim.Adam(fused=True).step()`) gives, so the switch (`DDPGConfig.update`) leaves every DDPG
result unchanged; where the fast path fails, the learner falls back and says so once."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest
import torch

import agent.ddpg_fast
import agent.ddpg_update
from agent.ddpg import DDPGConfig, Learner, ReplayMemory
from agent.ddpg_fast import FusedAdam, backward, forward, layer_views
from agent.ddpg_update import fast_path_works, mlp

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _assert_same_state(ours: dict, reference: dict) -> None:
    for name, network in reference.items():
        if name in ("updates", "smoothing_rng"):  # TD3's update count and generator state
            assert ours[name] == network, name
        elif "opt" in name:
            for p, state in network["state"].items():
                for key, value in state.items():
                    assert torch.equal(ours[name]["state"][p][key], value), (name, p, key)
        else:
            for key, value in network.items():
                assert torch.equal(ours[name][key], value), (name, key)


TD3 = {"twin_critics": True, "target_noise": 0.2, "target_noise_clip": 0.5, "policy_delay": 2}
"""TD3's three mends at the paper's values (Fujimoto et al. 2018)."""

MENDS = [{}, TD3, {"twin_critics": True}, {"target_noise": 0.3, "target_noise_clip": 0.1},
         {"policy_delay": 3}]  # fmt: skip
"""DDPG, TD3, and each mend alone."""


@pytest.mark.parametrize("mends", MENDS)
@pytest.mark.parametrize(("hidden", "batch_size"), [((64, 64), 64), ((16, 8, 4), 48)])
def test_update_is_bit_identical_to_autograd(hidden, batch_size, mends):
    config = DDPGConfig(hidden=hidden, batch_size=batch_size, seed=5, **mends)
    ours, reference = Learner(config), Learner(replace(config, update="autograd"))
    assert ours.fast is not None and reference.fast is None
    memory, rng = ReplayMemory.of_noise(500, seed=1), np.random.default_rng(2)
    for k in range(300):
        batch = memory.sample(rng, batch_size)
        assert ours.update(batch) == reference.update(batch), k
    _assert_same_state(ours.state_dict(), reference.state_dict())


@pytest.mark.parametrize("mends", [{}, TD3])
def test_update_continues_bit_identically_after_load_state_dict(mends):
    config = DDPGConfig(seed=2, **mends)
    first, memory, rng = Learner(config), ReplayMemory.of_noise(300, seed=3), np.random.default_rng(4)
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


@pytest.mark.parametrize("mends", [{}, TD3])
def test_the_reference_continues_a_fast_checkpoint_bit_identically(mends):
    config = DDPGConfig(seed=7, **mends)
    fast, memory, rng = Learner(config), ReplayMemory.of_noise(300, seed=5), np.random.default_rng(6)
    for _ in range(11):  # an odd count: the checkpoint falls between an update and its actor step
        fast.update(memory.sample(rng, 64))
    reference = Learner(replace(config, update="autograd"))
    reference.load_state_dict(copy.deepcopy(fast.state_dict()))
    for _ in range(10):
        batch = memory.sample(rng, 64)
        assert fast.update(batch) == reference.update(batch)
    _assert_same_state(reference.state_dict(), fast.state_dict())


def test_a_broken_fast_path_falls_back_to_the_reference_and_says_so_once(monkeypatch, capsys):
    def broken(self, batch):
        raise AttributeError("module 'torch' has no attribute '_fused_adam_'")

    monkeypatch.setattr(agent.ddpg_fast.FastUpdate, "__call__", broken)
    agent.ddpg_update.fast_path_works.cache_clear()
    try:
        learners = [Learner(DDPGConfig(seed=1)) for _ in range(3)]
        assert all(learner.fast is None for learner in learners)
        message = capsys.readouterr().err.strip().splitlines()
        assert len(message) == 1 and "autograd update" in message[0] and "_fused_adam_" in message[0]
        batch = ReplayMemory.of_noise(100, seed=0).sample(np.random.default_rng(0), 64)
        assert np.isfinite(learners[0].update(batch))
    finally:
        agent.ddpg_update.fast_path_works.cache_clear()
    monkeypatch.undo()
    assert fast_path_works() and Learner(DDPGConfig(seed=1)).fast is not None


def _by_hand_target(learner: Learner, batch: list[torch.Tensor], epsilon: torch.Tensor) -> torch.Tensor:
    """TD3's y = R + d min(Q′_1, Q′_2)(s′, clip(μ′(s′) + clip(ε, −c, c), −1, 1)), from the modules."""
    _, _, reward, next_obs, discount = batch
    with torch.no_grad():
        action = (
            learner.actor_target(next_obs)
            + epsilon.clamp(-TD3["target_noise_clip"], TD3["target_noise_clip"])
        ).clamp(-1.0, 1.0)
        x = torch.cat([next_obs, action], dim=1)
        return reward + discount * torch.minimum(learner.critic_target(x), learner.critic2_target(x))


def test_td3_regresses_both_critics_on_the_clipped_smoothed_target_and_delays_the_actor():
    learner = Learner(DDPGConfig(seed=4, update="autograd", **TD3))
    batch = ReplayMemory.of_noise(200, seed=8).sample(np.random.default_rng(9), 64)
    smoothing_rng = np.random.default_rng([4, agent.ddpg_update.SMOOTHING_ENTROPY])
    epsilon = torch.from_numpy(smoothing_rng.standard_normal((64, 1), np.float32)) * TD3["target_noise"]
    target = _by_hand_target(learner, batch, epsilon)
    obs, action = batch[0], batch[1]
    critics = [copy.deepcopy(learner.critic), copy.deepcopy(learner.critic2)]
    losses = [
        torch.nn.functional.mse_loss(c(torch.cat([obs, action], 1)), target).item() for c in critics
    ]
    actor, targets = copy.deepcopy(learner.actor.state_dict()), copy.deepcopy(learner.targets)
    assert learner.update(batch) == pytest.approx(sum(losses) / 2, rel=1e-6)
    assert not torch.equal(learner.critic2[0].weight, critics[1][0].weight)  # both critics stepped
    assert all(torch.equal(a, learner.actor.state_dict()[k]) for k, a in actor.items())  # delayed
    assert all(torch.equal(a, b) for a, b in zip(targets, learner.targets, strict=True))
    learner.update(batch)  # the second: the actor steps and the targets follow
    assert not torch.equal(learner.actor[0].weight, actor["0.weight"])
    assert not torch.equal(learner.targets[0], targets[0])


def test_the_smoothing_noise_is_clipped_seeded_and_off_at_zero():
    learner, twin = Learner(DDPGConfig(seed=1, **TD3)), Learner(DDPGConfig(seed=1, **TD3))
    mean = torch.full((10_000, 1), 0.9)
    smoothed = learner.smoothed(mean)
    assert (
        smoothed.max() == 1.0 and smoothed.min() >= 0.9 - TD3["target_noise_clip"] - 1e-6
    )  # and the pedal's 1
    assert torch.equal(smoothed, twin.smoothed(mean))  # the same seed draws the same ε
    assert not torch.equal(smoothed, learner.smoothed(mean))  # the stream goes on
    assert Learner(DDPGConfig(seed=1)).smoothed(mean) is mean


def test_a_scaled_learning_rate_is_the_same_on_both_paths_and_changes_the_step():
    config = DDPGConfig(seed=6)
    ours, reference = Learner(config), Learner(replace(config, update="autograd"))
    unscaled = Learner(config)
    memory, rng = ReplayMemory.of_noise(300, seed=7), np.random.default_rng(8)
    for learner in (ours, reference):
        learner.set_lr_scale(0.25)
    assert ours.actor_opt.param_groups[0]["lr"] == 0.25 * config.actor_lr
    assert ours.critic_opt.param_groups[0]["lr"] == 0.25 * config.critic_lr
    for k in range(20):
        batch = memory.sample(rng, 64)
        loss = ours.update(batch)
        assert loss == reference.update(batch), k
        unscaled.update(batch)
    _assert_same_state(ours.state_dict(), reference.state_dict())
    actor, plain = ours.state_dict()["actor"], unscaled.state_dict()["actor"]
    assert not all(torch.equal(actor[k], plain[k]) for k in actor)  # the rate reached the step
