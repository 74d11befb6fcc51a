"""`apprentice irl cluster`'s service: a demonstration set grouped by driver → intentions.json.

Reads the `driver` column only; the `style` column (the true style of a generated set) is never read
here, so the clustering is unlabelled. Every refusal is an `InputError` naming the file, raised before
any expert is fitted or any SUMO episode runs: a set with one driver, a driver with a single episode
or with no good one, K larger than the number of drivers, a set whose scenario changed since it was
recorded (its sidecar's files hash), and under `constants = "intention"` a driver with no good
episode that ended `stopped` (its constants are measured on those). The method: `irl.driver_gradients`
(each driver's linear expert and GIRL terms), then `irl.multi_intent` (Σ-GIRL's EM, K by BIC or given,
bootstrap intervals) with every intention on the default constants (`fixed`), or
`irl.multi_intent_constants` (each intention its own constants and ω, `intention`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from irl.demo_constants import episode_constants, measured_on
from irl.demos.dataset import DemoSet, check_recorded_scenario
from irl.driver_gradients import DriverTerms, driver_terms
from irl.girl_inputs import GIRL_GAMMA, SOURCES
from irl.multi_intent import Mixture, bootstrap_weights, driver_gradient, select
from irl.multi_intent_constants import (
    CRITERIA,
    LIKELIHOODS,
    IntentFit,
    IntentUnit,
    intention_intervals,
    select_intentions,
)
from irl.reward_features import DEFAULT_REWARD_CONFIG
from irl.reward_fit import rule_columns
from irl.reward_terms import check_feature_set, terms_of
from sumo_net.errors import InputError
from sumo_net.pools import make_pool
from sumo_net.ranges import BOOTSTRAP_RESAMPLES, SEED, Range

K_MAX = 6
"""Largest K that BIC tries when K is not given (capped by the number of drivers)."""

INTENTION_CONSTANTS = ("fixed", "intention")
"""`fixed`: every intention on `DEFAULT_REWARD_CONFIG` (Σ-GIRL's EM, `irl.multi_intent`); `intention`:
each intention its constants measured from its drivers' demonstrations (`irl.multi_intent_constants`).
"""
INTENTIONS = Range(1, 100, "intentions", integer=True)
INTENTION_INDEX = Range(0, 99, integer=True)
"""Which intention of an intentions.json (0, 1, …)."""
DRIVER_ROLLOUTS = Range(2, 10_000, "episodes", integer=True)
"""Rollouts of each driver's expert (two or more: the likelihood needs their spread)."""


@dataclass(frozen=True)
class ClusterSettings:
    """How the drivers are clustered: reward features, gradient source, rollouts per driver (None: as
    many as it drove), K (None: chosen by the criterion over 1..k_max), bootstrap resamples and seed;
    the intentions' constants (`INTENTION_CONSTANTS`), and under `intention` the likelihood, the
    criterion and the rules, {term: fixed weight}, whose weights every intention shares (GIRL then
    recovers the style terms', `irl.multi_intent.rule_grid`; `irl.multi_intent_constants`; `fixed`
    is Σ-GIRL's likelihood and BIC on the simplex)."""

    features: str | tuple[str, ...] = "smooth"
    source: str = "rollouts"
    rollouts: int | None = 100
    k: int | None = None
    k_max: int = K_MAX
    bootstrap: int = 100
    seed: int = 0
    constants: str = "fixed"
    likelihood: str = "girl"
    criterion: str = "BIC"
    rules: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "features", check_feature_set(self.features))
        if self.source not in SOURCES:
            raise InputError(f"source must be one of {', '.join(SOURCES)}, got {self.source!r}")
        if self.rollouts is not None:
            DRIVER_ROLLOUTS.check("rollouts", self.rollouts)
        if self.k is not None:
            INTENTIONS.check("k", self.k)
        INTENTIONS.check("k_max", self.k_max)
        BOOTSTRAP_RESAMPLES.check("bootstrap", self.bootstrap)
        SEED.check("seed", self.seed)
        for name, choices in (("constants", INTENTION_CONSTANTS), ("likelihood", LIKELIHOODS),
                              ("criterion", CRITERIA)):  # fmt: skip
            value = getattr(self, name)
            if value not in choices:
                raise InputError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
        if self.constants == "fixed" and (self.likelihood, self.criterion) != ("girl", "BIC"):
            raise InputError("a likelihood or criterion other than girl, BIC needs constants intention")
        if self.rules and self.constants == "fixed":
            raise InputError("rules in the clustering need constants intention")
        rule_columns(self.rules, self.features)


def checked_drivers(path: Path, demos: DemoSet, k: int | None) -> np.ndarray:
    """(episodes,) each episode's driver id, after the refusals of the module docstring."""
    table = demos.episode_table()
    drivers = table["driver"].astype(str).to_numpy()
    names, counts = np.unique(drivers, return_counts=True)
    if len(names) < 2:
        raise InputError(f"{path}: one driver ({names[0]}): clustering needs two or more drivers")
    if counts.min() < 2:
        single = names[counts < 2][0]
        raise InputError(f"{path}: driver {single} has a single episode (each driver needs two or more)")
    good = set(drivers[table["label"].to_numpy() == "good"])
    if len(good) < len(names):
        bad_only = next(name for name in names if name not in good)
        raise InputError(f"{path}: driver {bad_only} has no good episode (its expert is fitted on them)")
    if k is not None and k > len(names):
        raise InputError(f"{path}: K = {k} intentions but the set has only {len(names)} drivers")
    return drivers


def cluster(demos_path: Path, settings: ClusterSettings, workers: int) -> dict[str, Any]:
    """intentions.json's content for the set at `demos_path` (checked first, module docstring)."""
    units, constants, gradients_seconds = gradients(demos_path, settings, workers)
    return clustering(units, settings, gradients_seconds, constants)


def stopped_constants(path: Path, demos: DemoSet, drivers: np.ndarray) -> list[np.ndarray]:
    """Each driver's (E_i, 3) constants' values (`irl.demo_constants.episode_constants`) of its good
    episodes that ended `stopped`, in order of first appearance; refused without one."""
    usable = measured_on(demos.episode_table()).to_numpy()
    out = []
    for name in dict.fromkeys(drivers):
        mine = (drivers == name) & usable
        if not mine.any():
            raise InputError(f"{path}: driver {name} has no good stopped episode (constants = intention "
                             "measures its constants on them)")  # fmt: skip
        out.append(episode_constants(demos.select(mine).trajectories()))
    return out


def gradients(
    demos_path: Path, settings: ClusterSettings, workers: int
) -> tuple[list[DriverTerms], list[np.ndarray] | None, float]:
    """The set checked (module docstring), then each driver's expert and GIRL terms, its constants'
    values under `constants = intention` (else None), and the terms' wall seconds: the costly half of
    `cluster`, apart so that a study can keep it across trials."""
    demos = DemoSet.load(demos_path)
    check_recorded_scenario(demos_path, demos.meta)
    drivers = checked_drivers(demos_path, demos, settings.k)
    constants = None
    if settings.constants == "intention":
        constants = stopped_constants(demos_path, demos, drivers)
    start = time.perf_counter()
    with make_pool(workers if settings.source == "rollouts" else 0) as pool:
        units = driver_terms(
            demos, drivers, settings.features, settings.source, pool, settings.seed, settings.rollouts
        )
    return units, constants, time.perf_counter() - start


def clustering(
    units: list[DriverTerms],
    settings: ClusterSettings,
    gradients_seconds: float = float("nan"),
    constants: list[np.ndarray] | None = None,
) -> dict[str, Any]:
    """intentions.json's content from the drivers' terms: the EM (K given or chosen), the intervals.
    `constants`: each driver's constants' values (`stopped_constants`), needed by `intention`."""
    start, cpu = time.perf_counter(), time.process_time()
    if settings.constants == "intention":
        fit, criteria, cache = select_intentions(
            [IntentUnit(u, c) for u, c in zip(units, constants, strict=True)], settings.features,
            settings.k_max, settings.k, settings.likelihood, settings.criterion, settings.seed,
            rule_columns(settings.rules, settings.features),
        )  # fmt: skip
        intervals = intention_intervals(fit, cache, settings.bootstrap, settings.seed) \
            if settings.bootstrap else None  # fmt: skip
    else:
        fit, criteria = select([driver_gradient(u.terms) for u in units], settings.k_max, settings.k)
        intervals = None
        if settings.bootstrap:
            terms = [u.terms for u in units]
            intervals = bootstrap_weights(terms, fit, settings.bootstrap, settings.seed)
    seconds = {
        "gradients": gradients_seconds,
        "clustering": time.perf_counter() - start,
        "clustering_cpu": time.process_time() - cpu,
    }
    return intentions_summary(units, fit, criteria, intervals, settings, seconds)


def intentions_summary(
    units: list[DriverTerms],
    fit: Mixture | IntentFit,
    criteria: dict[int, float],
    intervals: np.ndarray | None,
    settings: ClusterSettings,
    seconds: dict[str, float],
) -> dict[str, Any]:
    """intentions.json: each intention's ω (keyed by term, girl.json's form, so a learner can train on
    it) and its constants (`reward_config`), its 5–95 % intervals (None without bootstrap), prior and
    drivers; each driver's membership; K, the criterion's values and settings."""
    terms = terms_of(settings.features)
    spec = settings.features
    members = fit.responsibilities.argmax(axis=1)
    configs = fit.configs if isinstance(fit, IntentFit) else [DEFAULT_REWARD_CONFIG] * len(fit.weights)
    intentions = [
        {
            "weights": dict(zip(terms, fit.weights[k].tolist(), strict=True)),
            "intervals": None
            if intervals is None
            else dict(zip(terms, intervals[k].tolist(), strict=True)),
            "prior": float(fit.priors[k]),
            "drivers": [u.driver for u, m in zip(units, members, strict=True) if m == k],
            "terms": list(terms),
            "feature_set": spec if isinstance(spec, str) else list(spec),
            "reward_config": configs[k].as_dict(),
            "gamma": GIRL_GAMMA,
        }
        for k in range(len(fit.weights))
    ]
    drivers = [
        {
            "driver": u.driver,
            "intention": int(m),
            "responsibilities": fit.responsibilities[i].tolist(),
            "episodes": int(u.terms.shape[0]),
        }
        for i, (u, m) in enumerate(zip(units, members, strict=True))
    ]
    return {
        "k": len(fit.weights),
        "k_given": settings.k is not None,
        "criterion": "given" if settings.k is not None else settings.criterion,
        "criterion_values": {str(k): value for k, value in criteria.items()},
        "dispersion": fit.dispersion,
        "log_likelihood": fit.log_likelihood,
        "intentions": intentions,
        "drivers": drivers,
        "settings": {**settings.__dict__, "features": spec if isinstance(spec, str) else list(spec)},
        "seconds": seconds,
    }


def format_intentions(summary: dict[str, Any]) -> str:
    """K and how it was chosen, each intention's ω with its intervals, and its drivers."""
    how = (
        "given"
        if summary["k_given"]
        else f"by {summary['criterion']} "
        + ", ".join(f"K={k}: {v:.1f}" for k, v in summary["criterion_values"].items())
    )
    lines = [f"{summary['k']} intentions ({how}); over-dispersion φ {summary['dispersion']:.2f}"]
    lines.append(settings_line(summary["settings"]))
    for k, intention in enumerate(summary["intentions"]):
        bounds = intention["intervals"] or {name: (np.nan, np.nan) for name in intention["weights"]}
        weights = "  ".join(
            f"{name} {w:.3f} [{lo:.3f}, {hi:.3f}]"
            for (name, w), (lo, hi) in zip(intention["weights"].items(), bounds.values(), strict=True)
        )
        lines.append(f"  intention {k} (prior {intention['prior']:.2f}): {weights}")
        if summary["settings"]["constants"] == "intention":
            config = intention["reward_config"]
            lines.append(
                f"    constants: b_c {config['comfortable_decel']:.2f} m/s², "
                f"d* {config['d_star']:.2f} m, cruise share {config['cruise_share']:.2f}"
            )
        lines.append(f"    drivers: {', '.join(intention['drivers'])}")
    cost = summary["seconds"]
    lines.append(
        f"  gradients {cost['gradients']:.1f} s, clustering {cost['clustering']:.1f} s "
        f"({cost['clustering_cpu']:.1f} CPU s)"
    )
    return "\n".join(lines)


def settings_line(settings: dict[str, Any]) -> str:
    """The clustering's model in one line: its constants, likelihood and any fixed rule weights."""
    line = f"  constants {settings['constants']}, likelihood {settings['likelihood']}"
    if settings["rules"]:
        fixed = ", ".join(f"{name} {weight:g}" for name, weight in settings["rules"].items())
        line += f"; rules at fixed weights: {fixed} (GIRL recovers the other terms)"
    return line


def export_intention(intentions_path: Path, k: int, demos_path: Path, out: Path) -> list[str]:
    """Write intention k of `intentions_path` as a run's inputs under `out`: `girl.json` (its ω in
    girl.json's form, which `irl.reward.Reward.from_girl` reads) and `demos.csv` (the episodes of its
    drivers, taken from `demos_path`), so that `apprentice train policy|reinforce|ddpg --run out`
    trains one policy on that intention. Returns its drivers.

    Raises:
        InputError: (one line naming the file) if the file is not an intentions.json, k is not one of
            its intentions, or the set lacks one of the intention's drivers.
    """
    import json

    from sumo_net.files import write_json

    try:
        intention = json.loads(intentions_path.read_text())["intentions"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError) as error:
        raise InputError(f"{intentions_path}: not an intentions.json ({error!r})") from None
    if not 0 <= k < len(intention):
        raise InputError(f"{intentions_path}: no intention {k} (it holds 0..{len(intention) - 1})")
    chosen = intention[k]
    demos = DemoSet.load(demos_path)
    drivers = demos.episode_table()["driver"].astype(str)
    missing = sorted(set(chosen["drivers"]) - set(drivers))
    if missing:
        raise InputError(f"{demos_path}: no driver {missing[0]} of intention {k} in this set")
    out.mkdir(parents=True, exist_ok=True)
    demos.select(drivers.isin(chosen["drivers"]).to_numpy()).save(out / "demos.csv")
    write_json(out / "girl.json", {**chosen, "intention": k, "intentions": str(intentions_path)})
    return list(chosen["drivers"])
