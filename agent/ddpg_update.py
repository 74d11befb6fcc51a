"""DDPG's networks and their update, eqs. 7–8 and the soft target update, as plain autograd.

`Learner` holds the actor μ, the critic Q, their targets μ′, Q′ and two Adam optimisers (Table I's
learning rates). One update on a minibatch (s, a, R, s′, d) of the replay memory is

    critic (eq. 7):  L = 1/N Σ_i (Q(s_i, a_i) − y_i)²,  y_i = R_i + d_i Q′(s′_i, μ′(s′_i))
    actor (eq. 8):   ascent on 1/N Σ_i Q(s_i, μ(s_i)), i.e. descent on −mean Q
    targets:         θ′ ← (1 − τ) θ′ + τ θ

where R is the n-step reward sum and d its discount (γ^n, or 0 at `terminated`; `agent.ddpg`).
`reference_update` writes it as a reader checks it: modules, `backward()`, `torch.optim.Adam`.

TD3's three mends (Fujimoto, van Hoof, Meger 2018, Algorithm 1), each a `DDPGConfig` option and off by
default (then the update above, unchanged):

    clipped double Q (`twin_critics`): two critics Q_1, Q_2 and their targets, each regressed on
        y_i = R_i + d_i min(Q′_1(s′_i, ã_i), Q′_2(s′_i, ã_i)); the actor ascends Q_1 alone
    target policy smoothing (`target_noise` σ̃ > 0, `target_noise_clip` c):
        ã_i = clip(μ′(s′_i) + clip(ε_i, −c, c), −1, 1),  ε_i ~ N(0, σ̃²)   (else ã_i = μ′(s′_i))
    delayed updates (`policy_delay` k): the actor step and the soft target update only after every
        k-th critic step (TD3's k = 2; k = 1 is DDPG)

ε comes from the learner's own generator (`Learner.smoothing_noise`, seeded by the config's seed), so
both code paths draw the same numbers and a checkpoint resumes the stream.

The switch (`DDPGConfig.update`): `"fast"` (the default) runs the same update through
`agent.ddpg_fast`, which calls the kernels autograd and Adam call, by hand and without their per-call
Python, bit for bit this reference at about a third of its cost (tests/agent/test_mlp.py,
`bench/ddpg_speed.py`). Its private torch ops may change with a torch upgrade: `fast_path_works`
tries it once per process against this reference, and if it fails or differs the learner falls back
to `"autograd"` and says so once on stderr. `"autograd"` always runs this reference.
"""

from __future__ import annotations

import copy
import functools
import itertools
import sys
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import nn

if TYPE_CHECKING:
    from agent.ddpg import DDPGConfig
    from agent.ddpg_fast import FastUpdate

UPDATES = ("fast", "autograd")
"""`DDPGConfig.update`'s values: the hand-written fast path or the autograd reference."""

SMOOTHING_ENTROPY = 0x7D3
"""Mixed with the config's seed into the target smoothing noise's generator (`Learner`), so that its
stream is none of `agent.ddpg.TrainingState`'s children of the seed alone."""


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


class Learner:
    """Actor, critic(s), their targets and Adam optimisers; `update` is one step of eqs. 7–8 and τ
    (with TD3's mends where the config turns them on).

    `update` is `"fast"` or `"autograd"` (`UPDATES`); the fast path is used only where
    `fast_path_works`. Checkpoints hold the modules' and optimisers' state dicts, the same for both,
    and, with TD3's options, the update count and the smoothing generator's state.
    """

    def __init__(self, config: DDPGConfig) -> None:
        """Networks of `config.hidden` seeded by `config.seed`; `config.update` picks the path."""
        with torch.random.fork_rng(devices=[]):  # seeded initialisation, torch's global state untouched
            torch.manual_seed(config.seed)
            width = config.input_map.width
            self.actor = mlp([width, *config.hidden, 1], squash=True)
            self.critic = mlp([width + 1, *config.hidden, 1], squash=False)
            if config.twin_critics:  # drawn after the others, which stay as without it
                self.critic2 = mlp([width + 1, *config.hidden, 1], squash=False)
        self.critics = ["critic", "critic2"] if config.twin_critics else ["critic"]
        """The critics' attribute names (`critic2`: clipped double Q's, `DDPGConfig.twin_critics`)."""
        parts = ("", "_target", "_opt")
        self.networks = tuple(f"{n}{part}" for part in parts for n in ("actor", *self.critics))
        """What a checkpoint holds: the actor and each critic, their targets and their optimisers."""
        for name in ("actor", *self.critics):
            target = copy.deepcopy(getattr(self, name)).requires_grad_(False)
            setattr(self, f"{name}_target", target)
        lr = {name: config.critic_lr for name in self.critics} | {"actor": config.actor_lr}
        for name, rate in lr.items():
            setattr(
                self, f"{name}_opt", torch.optim.Adam(getattr(self, name).parameters(), rate, fused=True)
            )
        modules = ["actor", *self.critics]
        self.online = [p.detach() for n in modules for p in getattr(self, n).parameters()]
        self.targets = [p.detach() for n in modules for p in getattr(self, f"{n}_target").parameters()]
        self.tau, self.batch_size = config.tau, config.batch_size
        self.smoothing = (config.target_noise, config.target_noise_clip)
        self.smoothing_rng = np.random.default_rng([config.seed, SMOOTHING_ENTROPY])
        self.policy_delay, self.updates = config.policy_delay, 0
        self.base_lr = lr
        """Each optimiser's learning rate at scale 1 (`set_lr_scale`)."""
        self.fast: FastUpdate | None = None
        if config.update == "fast" and fast_path_works():
            from agent.ddpg_fast import FastUpdate

            self.fast = FastUpdate(self)

    def set_lr_scale(self, scale: float) -> None:
        """Every optimiser's learning rate at `scale` × its configured one (`DDPGConfig.lr_decay_from`'s
        schedule); the fast path's Adam steps take the new rate too."""
        for name, rate in self.base_lr.items():
            getattr(self, f"{name}_opt").param_groups[0]["lr"] = rate * scale
        if self.fast is not None:
            self.fast.bind()

    def update(self, batch: list[torch.Tensor]) -> float:
        """One update on a minibatch [s (N, 9), a (N, 1), R (N, 1), s′ (N, 9), d (N, 1)]; returns L
        (with two critics the mean of their losses)."""
        return self.fast(batch) if self.fast is not None else reference_update(self, batch)

    def smoothed(self, next_action: torch.Tensor) -> torch.Tensor:
        """ã = clip(μ′(s′) + clip(ε, −c, c), −1, 1), ε ~ N(0, σ̃²) per row of μ′(s′) (N, 1) (target
        policy smoothing); μ′(s′) itself when σ̃ = 0."""
        std, clip = self.smoothing
        if std == 0.0:
            return next_action
        noise = self.smoothing_rng.standard_normal(next_action.shape, dtype=np.float32)
        epsilon = torch.from_numpy(noise).mul_(std).clamp_(-clip, clip)
        return (next_action + epsilon).clamp_(-1.0, 1.0)

    def actor_turn(self) -> bool:
        """Count a critic step; whether the actor and the targets step after it (every
        `policy_delay`-th, TD3's delayed updates; every one when it is 1)."""
        self.updates += 1
        return self.updates % self.policy_delay == 0

    def state_dict(self) -> dict[str, Any]:
        state = {name: getattr(self, name).state_dict() for name in self.networks}
        if self.policy_delay > 1:
            state["updates"] = self.updates
        if self.smoothing[0] > 0.0:
            state["smoothing_rng"] = self.smoothing_rng.bit_generator.state
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for name in self.networks:
            getattr(self, name).load_state_dict(state[name])
        if self.policy_delay > 1:
            self.updates = int(state["updates"])
        if self.smoothing[0] > 0.0:
            self.smoothing_rng.bit_generator.state = state["smoothing_rng"]
        if self.fast is not None:
            self.fast.bind()
            return
        for name in ("actor", *self.critics):  # the fast path's checkpoints share one step tensor,
            for param_state in getattr(self, f"{name}_opt").state.values():  # which Adam's step
                param_state["step"] = param_state["step"].clone()  # would count once per parameter


def reference_update(learner: Learner, batch: list[torch.Tensor]) -> float:
    """One step of each critic (eq. 7), one actor step (eq. 8) and a soft target update (on the
    `policy_delay`-th critic step), by autograd; returns L (the critics' mean)."""
    obs, action, reward, next_obs, discount = batch
    with torch.no_grad():
        next_action = learner.smoothed(learner.actor_target(next_obs))
        next_input = torch.cat([next_obs, next_action], dim=1)
        next_q = learner.critic_target(next_input)
        if len(learner.critics) == 2:  # clipped double Q: the lower of the two targets
            next_q = torch.minimum(next_q, learner.critic2_target(next_input))
        target = reward + discount * next_q
    losses, critic_input = [], torch.cat([obs, action], dim=1)
    for name in learner.critics:
        loss = nn.functional.mse_loss(getattr(learner, name)(critic_input), target)
        optimiser = getattr(learner, f"{name}_opt")
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(loss.item())
    if learner.actor_turn():
        actor_loss = -learner.critic(torch.cat([obs, learner.actor(obs)], dim=1)).mean()
        learner.actor_opt.zero_grad()
        actor_loss.backward()
        learner.actor_opt.step()
        with torch.no_grad():
            torch._foreach_lerp_(learner.targets, learner.online, learner.tau)
    return sum(losses) / len(losses)


@functools.cache
def fast_path_works() -> bool:
    """Whether `agent.ddpg_fast` runs here and gives this reference's numbers, bit for bit, on a few
    updates of small networks, as DDPG and with TD3's three mends (tried once per process); if not,
    one line on stderr says why."""
    try:
        from agent.ddpg import DDPGConfig

        small = DDPGConfig(hidden=(8, 4), batch_size=16, memory_size=64, update="autograd")
        td3 = replace(small, twin_critics=True, target_noise=0.2, policy_delay=2)
        for config in (small, td3):
            _compare_paths(config)
    except Exception as error:  # a torch upgrade may rename, remove or change any private op
        why = f"{type(error).__name__}: {error}"
        print(f"agent.ddpg_fast does not work with torch {torch.__version__} ({why}); DDPG uses the "
              "autograd update (the same numbers, slower)", file=sys.stderr)  # fmt: skip
        return False
    return True


def _compare_paths(config: DDPGConfig) -> None:
    """Three updates of the fast path and of the reference from one start; ArithmeticError if their
    losses or weights differ."""
    from agent.ddpg_fast import FastUpdate

    fast, reference = Learner(config), Learner(config)
    fast.fast = FastUpdate(fast)
    generator = torch.Generator().manual_seed(0)
    for _ in range(3):
        width = config.input_map.width
        batch = [torch.randn(16, k, generator=generator) for k in (width, 1, 1, width, 1)]
        if fast.update(batch) != reference.update(batch):
            raise ArithmeticError("its loss differs from the autograd update's")
    mine, theirs = fast.state_dict(), reference.state_dict()
    modules = [n for n in fast.networks if not n.endswith("_opt")]
    pairs = [(mine[n][k], theirs[n][k]) for n in modules for k in theirs[n]]
    if any(not torch.equal(a, b) for a, b in pairs):
        raise ArithmeticError("its weights differ from the autograd update's")
