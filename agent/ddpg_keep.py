"""DDPG's kept actor chosen on a validation batch of the training roads (`DDPGConfig.keep`).

The greedy rule (`keep = "greedy"`, `agent.ddpg_stop.best_episode`) keeps the actor of the check whose
greedy run succeeded from every greedy start with the highest mean return. With the roads in turn that
check saw one road, so the choice is partly its road's luck: a success's greedy return ranges −0.33 to
−0.42 by road on configs/family_rules.toml, and with 600 episodes seed 1 kept a later actor, better on
its road, that drives 64.3 / 31.1 % of the family batch where the 300-episode one drives 80.0 / 85.1 %
(bench/reward_roads.md, "DDPG with twice the episodes"). `keep = "validation"`:

1. During training, `Candidates` holds the actors of each road's `keep_per_road` best checks: greedy
   successes from every start on that road, by mean greedy return (the earlier check on ties). The
   greedy rule's pick is always one of them, being the best on its own road. The last actor joins them
   at the end. Each is 9·64 + 64·64 + 64 + … ≈ 4,900 floats, so the memory and the checkpoint stay small.
2. After training, `validate` drives every candidate without noise on `validation_cases`: every road of
   the config from its departure at `validation_starts` speeds drawn uniformly in `validation_speeds`
   from a stream of the seed of its own (so not the evaluation batch's grid of 30, 40, … 90 km/h), each
   capped by `sumo_net.trajectory.fair_start_on`, the cap of the evaluation's batches. The egos of
   several candidates share one vector simulation (`agent.greedy.drive_greedy`).
3. The kept actor has the most validation successes (`sumo_net.trajectory.success`), then the highest
   mean validation return Σγ^k r_k, then the earlier check (`kept_row`); with `keep_within = k > 0`,
   the highest mean return among the candidates at most k successes below the most.

With `actor_averages` (β, …), each candidate brings beside it the exponential moving average of the
actor's weights at its check (`ActorAverage`, one per β), and the last actor its average at the end:
averaged iterates (Polyak and Juditsky 1992) jitter less from update to update than the last one.
They are validated and ranked as the others.

Training is untouched (the validation runs after it, in a simulation of its own; the averages only
read the actor), so the log and the stop rule are the greedy rule's, bit for bit. `validation.csv` in
the DDPG folder holds a row per candidate, `validation_cases.csv` the cases.
"""

from __future__ import annotations

import copy
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
import torch

from agent.actor import Layers
from agent.greedy import SEED_STREAMS, drive_greedy, episode_seed, float64_layers, rewarded_egos
from irl.reward import Reward
from sumo_net.files import write_csv
from sumo_net.trajectory import fair_start_on

if TYPE_CHECKING:
    from agent.ddpg import DDPGConfig

KEEP_RULES = ("greedy", "validation")
"""`DDPGConfig.keep`'s values: the greedy checks' best success, or the candidates' best on validation."""

SIMULATION_EGOS = 512
"""Egos per validation simulation at most: the candidates are driven in groups that fit (8 candidates
of configs/family_rules.toml's 56–63 cases each; a group runs until its slowest ego ends)."""

VALIDATION_COLUMNS = (
    "check", "source", "greedy_road", "greedy_return", "validation_successes", "validation_cases",
    "validation_return", "validation_success", "kept",
)  # fmt: skip
"""`validation.csv`, a row per candidate: its check (log row; the last for the last actor), `source`
(`road best` or `last`; `road best, average β` or `last, average β` for `ActorAverage`'s), the
check's greedy road and mean greedy return (−1 and NaN for the last actor unless it is a road's
best), its successes of the validation's cases, their mean return Σγ^k r_k, each case's "S"/"F"
(`validation_cases.csv`'s order), and whether it is the kept actor."""


class ActorAverage:
    """An exponential moving average θ̄ of the actor's weights θ, updated after each DDPG update:
    θ̄ ← β_k θ̄ + (1 − β_k) θ, β_k = min(β, (1 + k) / (10 + k)) after the k-th update (the warm-up of
    TensorFlow's ExponentialMovingAverage with num_updates: early on the average spans about the last
    k / 9 updates rather than the untrained actor; β = 0.999 spans 1,000 updates, about 3 of
    configs/family_rules.toml's training episodes, once k > 9,000)."""

    def __init__(self, beta: float, actor: torch.nn.Module) -> None:
        self.beta, self.updates = beta, 0
        self.names = [name for name, _ in actor.named_parameters()]
        self.online = [p.detach() for p in actor.parameters()]
        """The actor's parameters, which its optimiser steps in place."""
        self.weights = [p.clone() for p in self.online]

    def step(self) -> None:
        """Move θ̄ towards the actor's θ after one update."""
        self.updates += 1
        beta = min(self.beta, (1.0 + self.updates) / (10.0 + self.updates))
        torch._foreach_lerp_(self.weights, self.online, 1.0 - beta)

    def actor(self) -> dict[str, torch.Tensor]:
        """θ̄ as a copy of the actor's state dict."""
        return {name: w.clone() for name, w in zip(self.names, self.weights, strict=True)}

    def state_dict(self) -> dict[str, Any]:
        return {"updates": self.updates, "weights": [w.clone() for w in self.weights]}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.updates = int(state["updates"])
        for mine, saved in zip(self.weights, state["weights"], strict=True):
            mine.copy_(saved)


class Candidates:
    """The actors of each greedy road's `per_road` best all-start successes (step 1 of the module)."""

    def __init__(self, per_road: int) -> None:
        self.per_road = per_road
        self.by_road: dict[int, list[dict[str, Any]]] = {}
        """Road → its best checks, best first: {"check", "road", "greedy_return", "actor"}."""

    def offer(
        self, row: dict[str, Any], actor: torch.nn.Module, averages: tuple[ActorAverage, ...] = ()
    ) -> None:
        """Keep the actor of the log row `row` (the greedy run that used it), with the `averages` at
        its check, if it succeeded from every start and is among its road's `per_road` best."""
        if not row["greedy_success"]:
            return
        best = self.by_road.setdefault(int(row["greedy_road"]), [])
        if len(best) == self.per_road and row["greedy_return"] <= best[-1]["greedy_return"]:
            return
        entry = {"check": int(row["episode"]), "road": int(row["greedy_road"]),
                 "greedy_return": float(row["greedy_return"]),
                 "actor": copy.deepcopy(actor.state_dict()),
                 "averages": [average.actor() for average in averages]}  # fmt: skip
        best.append(entry)
        best.sort(key=lambda e: (-e["greedy_return"], e["check"]))
        del best[self.per_road :]

    def entries(self) -> list[dict[str, Any]]:
        """Every candidate, by check."""
        return sorted((e for best in self.by_road.values() for e in best), key=lambda e: e["check"])

    def state_dict(self) -> list[dict[str, Any]]:
        return self.entries()

    def load_state_dict(self, state: list[dict[str, Any]]) -> None:
        self.by_road = {}
        for entry in state:
            self.by_road.setdefault(entry["road"], []).append(dict(entry))
        for best in self.by_road.values():
            best.sort(key=lambda e: (-e["greedy_return"], e["check"]))


def validation_cases(config: DDPGConfig, scenarios: list[Any]) -> tuple[np.ndarray, np.ndarray]:
    """The validation's cases, road-major: (road index (M,), start speed m/s (M,)). Per road,
    `validation_starts` speeds uniform in `validation_speeds` from the stream [seed, 0,
    `SEED_STREAMS["validation"]`] (training's episodes are ≥ 1), each capped by `fair_start_on` on
    the road (`scenarios`, the loaded roads in the config's order); starts the cap makes equal are
    one case, as in the evaluation's batches."""
    rng = np.random.default_rng([config.seed, 0, SEED_STREAMS["validation"]])
    low, high = config.validation_speeds
    drawn = rng.uniform(low, high, (len(scenarios), config.validation_starts))
    roads, speeds = [], []
    for r, scenario in enumerate(scenarios):
        fair = np.unique([fair_start_on(float(v), scenario) for v in drawn[r]])
        roads += [r] * len(fair)
        speeds += fair.tolist()
    return np.array(roads, dtype=np.int64), np.array(speeds)


def validate(
    actors: list[Layers], config: DDPGConfig, reward: Reward
) -> tuple[list[list[dict[str, Any]]], tuple[np.ndarray, np.ndarray]]:
    """Drive each actor (float64 layers) on every validation case without noise, the actors' egos in
    groups of one simulation (`SIMULATION_EGOS`); each actor's runs (`agent.greedy.drive_greedy`'s
    columns, in the cases' order) and the cases."""
    settings = config.greedy_settings()
    seed = episode_seed(config.seed, 0, "validation")
    roads = len(config.scenario) if isinstance(config.scenario, tuple) else 1
    most = roads * config.validation_starts  # cases before the equal ones merge
    group = max(1, SIMULATION_EGOS // most)
    egos = rewarded_egos(settings, reward, min(group, len(actors)) * most)
    runs: list[list[dict[str, Any]]] = []
    try:
        road, speeds = validation_cases(config, [r.scenario for r in egos.env.roads])
        for start in range(0, len(actors), group):
            chunk = actors[start : start + group]
            owner = np.repeat(np.arange(len(chunk)), len(road))
            tiled = (np.tile(road, len(chunk)), np.tile(speeds, len(chunk)))
            done = drive_greedy(egos, chunk, owner, *tiled, seed, settings)
            runs += [done[k * len(road) : (k + 1) * len(road)] for k in range(len(chunk))]
    finally:
        egos.env.close()
    return runs, (road, speeds)


def kept_row(rows: list[dict[str, Any]], within: int = 0) -> dict[str, Any]:
    """The candidate kept: of those with at least the most validation successes less `within`
    (`DDPGConfig.keep_within`), the best mean return, then the earlier check; with `within = 0` the
    most successes, then the best return."""
    least = max(r["validation_successes"] for r in rows) - within
    near = [r for r in rows if r["validation_successes"] >= least]
    return max(near, key=lambda r: (r["validation_return"], -r["check"]))


def keep_by_validation(
    candidates: Candidates, last: dict[str, Any], config: DDPGConfig, reward: Reward, out: Path
) -> dict[str, Any]:
    """Validate the candidates and the last actor (`last`: {"check", "actor", "averages"}) and
    their averages (`ActorAverage`), write `validation.csv` and `validation_cases.csv` into `out`; the
    kept row, with its "actor" weights and the validation's wall time (s, "seconds")."""
    clock = time.perf_counter()
    entries = [{**e, "source": "road best"} for e in candidates.entries()]
    if all(e["check"] != last["check"] for e in entries):
        entries.append({**last, "road": -1, "greedy_return": float("nan"), "source": "last"})
    entries = [averaged for entry in entries for averaged in _with_averages(entry, config)]
    actors = [float64_layers(_layers(e["actor"])) for e in entries]
    runs, cases = validate(actors, config, reward)
    rows = [_row(e, r) for e, r in zip(entries, runs, strict=True)]
    kept = kept_row(rows, config.keep_within)
    for row in rows:
        row["kept"] = row is kept
    write_csv(out / "validation.csv", pd.DataFrame(rows, columns=list(VALIDATION_COLUMNS)))
    pairs = [{"road": int(r), "speed": float(v)} for r, v in zip(*cases, strict=True)]
    write_csv(out / "validation_cases.csv", pd.DataFrame(pairs, columns=["road", "speed"]))
    actor = entries[rows.index(kept)]["actor"]
    return {**kept, "actor": actor, "seconds": time.perf_counter() - clock}


def _with_averages(entry: dict[str, Any], config: DDPGConfig) -> list[dict[str, Any]]:
    """A candidate, then its averaged actors, one per `DDPGConfig.actor_averages` β."""
    pairs = zip(config.actor_averages, entry.get("averages", []), strict=True)
    averaged = [{**entry, "actor": actor, "source": f"{entry['source']}, average {beta:g}"}
                for beta, actor in pairs]  # fmt: skip
    return [entry, *averaged]


def _row(entry: dict[str, Any], runs: list[dict[str, Any]]) -> dict[str, Any]:
    """A `validation.csv` row of one candidate from its validation runs."""
    return {
        "check": entry["check"], "source": entry["source"], "greedy_road": entry["road"],
        "greedy_return": entry["greedy_return"],
        "validation_successes": sum(r["greedy_success"] for r in runs),
        "validation_cases": len(runs),
        "validation_return": float(np.mean([r["greedy_return"] for r in runs])),
        "validation_success": "".join("S" if r["greedy_success"] else "F" for r in runs),
    }  # fmt: skip


def _layers(actor: dict[str, torch.Tensor]) -> Layers:
    """(weight, bias) numpy pairs of an actor's state dict, in layer order: `agent.ddpg.linear_layers`
    for a saved actor, without a network to load it into."""
    weights = [v.numpy() for k, v in actor.items() if k.endswith("weight")]
    biases = [v.numpy() for k, v in actor.items() if k.endswith("bias")]
    return list(zip(weights, biases, strict=True))
