"""The optimum of the run's recovered reward as a policy: `agent.planner.plan` on girl.json for each
road, driven in the env (issue #24: it separates a wrong reward from a weak learner).

Planning one road costs seconds to minutes (`bench/reward_roads.md` measures it), so each road is
planned once, on the pool's workers before the episodes (`plan_roads`), and its H grid kept in the run
under `optimum/<key>.npz`; the key hashes girl.json, γ, the road's files and the planner's grid, so a
new reward or an edited road plans again. Each worker loads a road's plan once (`road_policy`).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from agent.planner import PlannedPolicy, PlannerGrid, plan
from irl.reward import Reward
from sumo_net.files import atomic_write
from sumo_net.scenario import Scenario

OPTIMUM_CACHE = "optimum"
"""The plans inside a run: `<run>/optimum/<key>.npz`, H (n_d, n_v) of `agent.planner`."""


@dataclass(frozen=True)
class OptimumSpec:
    """What the optimum of a run is planned from: its girl.json, GIRL's γ and the cache folder."""

    girl: str
    """Path of the run's girl.json."""
    gamma: float
    """GIRL's discount, under which the reward was recovered and is optimised."""
    cache: str
    """Folder of the cached plans (`OPTIMUM_CACHE` in the run)."""

    def plan_path(self, folder: str) -> Path:
        """The cached plan of the road `folder`: named by a hash of everything the plan depends on."""
        digest = hashlib.sha256(Path(self.girl).read_bytes())
        digest.update(repr((self.gamma, repr(PlannerGrid()))).encode())
        digest.update(Scenario.load(folder).files_hash().encode())
        return Path(self.cache) / f"{digest.hexdigest()[:20]}.npz"


def planned(spec: OptimumSpec, folder: str) -> PlannedPolicy:
    """The optimum on the road `folder`: the cached plan, or planned now and cached (atomically)."""
    reward, scenario = Reward.from_girl(spec.girl), Scenario.load(folder)
    path = spec.plan_path(folder)
    if path.is_file():
        with np.load(path) as data:
            return PlannedPolicy(reward, spec.gamma, scenario, PlannerGrid(), data["h"])
    policy = plan(reward, spec.gamma, scenario)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(path, lambda f: np.savez(f, h=policy.h), binary=True)
    return policy


@lru_cache(maxsize=64)
def road_policy(spec: OptimumSpec, folder: str) -> PlannedPolicy:
    """`planned`, loaded once per worker process and road."""
    return planned(spec, folder)


def plan_unit(env: Any, unit: tuple[OptimumSpec, str]) -> str:
    """The pool's function (its env unused): plan one road into the cache; returns the plan's file."""
    spec, folder = unit
    planned(spec, folder)
    return str(spec.plan_path(folder))


def plan_roads(pool: Any, spec: OptimumSpec, folders: list[str]) -> int:
    """Plan every road of `folders` that has no cached plan, one road per task on the pool's workers;
    returns how many were planned."""
    missing = [f for f in dict.fromkeys(folders) if not spec.plan_path(f).is_file()]
    if missing:
        pool.map(plan_unit, [(spec, folder) for folder in missing], progress="optimum plans")
    return len(missing)
