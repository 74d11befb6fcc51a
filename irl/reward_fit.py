"""GIRL on the driving task, end to end: demonstrations and θ_E in, the `girl.json` result out.

The one service behind `apprentice irl fit` and the pipeline's `girl` stage (`fit_reward`), and the
`girl.json` schema that REINFORCE and DDPG read back (`girl_summary`; `irl.reward.Reward.from_girl`
takes its weights, feature set and reward constants, `girl_gamma` its γ). GIRL's γ is 0.995, the
expert's horizon.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from irl.demo_constants import CONSTANTS, demo_constants
from irl.demos.dataset import DemoSet, check_recorded_scenario
from irl.girl import ESTIMATORS, GirlResult, recover, recover_split
from irl.girl_accumulated import recover_accumulated
from irl.girl_inputs import GIRL_GAMMA, SOURCES, GirlInputs, girl_inputs, inputs_from_episodes
from irl.policy_io import LINEAR, ExpertClass, load_gaussian_policy
from irl.policy_parameters import LAST_LAYER, PARAMETER_SETS, PolicyParameters
from irl.reward_features import (
    DEFAULT_REWARD_CONFIG,
    PAPER_WEIGHTS,
    RewardConfig,
    check_feature_set,
    terms_of,
)
from sumo_net.errors import InputError
from sumo_net.pools import make_pool
from sumo_net.ranges import BOOTSTRAP_RESAMPLES, SEED

PIN_WIDTH = 0.25
"""A weight whose 5–95 % bootstrap interval is wider than this is not pinned by the data."""

OBJECTIVE_SIMPLEX = "simplex: argmin over the simplex of ‖J ω‖ (GIRL's)"
OBJECTIVE_SPLIT = "split: rule weights fixed, style ω = argmin_{ω ≥ 0} ‖J_r w_r + J_s ω‖ (NNLS)"
"""girl.json's `objective`: which problem gave ω (`irl.girl.recover`, `irl.girl.recover_split`)."""

BOOTSTRAP_MODES = ("fixed", "full")
"""fixed: θ_E held at the policy given (its fit on the whole set); full: θ_E refitted on each
resample of the episodes."""


@dataclass(frozen=True)
class GirlSettings:
    """How GIRL is run: reward features, gradient source, estimator, bootstrap resamples and mode, and
    the rule terms' fixed weights (`rules`; empty: GIRL's simplex problem, the paper's)."""

    features: str | tuple[str, ...] = "smooth"
    """A feature set's name (`irl.reward_terms.FEATURE_SETS`) or a list of term names."""
    source: str = "rollouts"
    """`rollouts` (on-policy episodes of θ_E) by default, not the paper's `demos`: the demonstrations are
    not samples of θ_E, and the exact optimum of their ω drives like none of the styles
    (`bench/reward_optimum.md`)."""
    estimator: str = "gpomdp"
    bootstrap: int = 100
    seed: int = 0
    bootstrap_mode: str = "fixed"
    rules: Mapping[str, float] = field(default_factory=dict)
    """{term: fixed weight > 0} of the rule terms (`irl.girl.recover_split`): GIRL then recovers only
    the other terms' weights, by non-negative least squares. Empty: the simplex problem."""
    parameters: str = "last_layer"
    """The expert's parameters the Jacobian is over (`irl.policy_parameters`): an MLP's `last_layer` or
    `all` of them; one and the same θ for the linear class."""
    constants: str = "fixed"
    """The reward's constants b_c, d*, k (`irl.demo_constants.CONSTANTS`): `fixed`, the normal driver's
    defaults; `demos`, measured from the good demonstrations. girl.json's `reward_config` holds them."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "features", check_feature_set(self.features))
        self.rule_columns()
        choices = {
            "source": SOURCES,
            "estimator": ESTIMATORS,
            "bootstrap_mode": BOOTSTRAP_MODES,
            "parameters": PARAMETER_SETS,
            "constants": CONSTANTS,
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise InputError(
                    f"{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}"
                )
        BOOTSTRAP_RESAMPLES.check("bootstrap", self.bootstrap)
        SEED.check("seed", self.seed)
        if self.rules and self.parameters != "last_layer":
            raise InputError(
                'the split between rules and style takes [girl] parameters = "last_layer" (dense scores)'
            )
        if self.bootstrap_mode == "full" and self.source != "demos":
            raise InputError(
                "bootstrap_mode full refits θ_E on resampled demonstrations: use --source demos"
            )

    def rule_columns(self) -> dict[int, float]:
        """`rules` as {feature column: fixed weight} (`rule_columns`)."""
        return rule_columns(self.rules, self.features)


def rule_columns(rules: Mapping[str, float], features: str | tuple[str, ...]) -> dict[int, float]:
    """`rules` ({term: fixed weight}) as {feature column: fixed weight}; `InputError` naming a rule that
    is not a term of the feature set, a weight that is not a positive number, or rules on every term."""
    if not isinstance(rules, Mapping):
        raise InputError(f"rules must be a table of term = weight, got {rules!r}")
    terms = terms_of(features)
    columns = {}
    for name, weight in rules.items():
        if name not in terms:
            raise InputError(f"rule {name!r} is not a term of the features ({', '.join(terms)})")
        positive = isinstance(weight, int | float) and not isinstance(weight, bool)
        if not (positive and np.isfinite(weight) and weight > 0):
            raise InputError(f"rule {name} = {weight!r}: a fixed weight must be a positive number")
        columns[terms.index(name)] = float(weight)
    if rules and len(columns) == len(terms):
        raise InputError("rules fix every term: leave one or more style terms for GIRL")
    return columns


def fit_girl(
    inputs: GirlInputs,
    gamma: float = GIRL_GAMMA,
    n_bootstrap: int = 0,
    seed: int = 0,
    rules: Mapping[int, float] | None = None,
    **options,
) -> GirlResult:
    """`irl.girl.recover` on the driving arrays, with their baseline groups; with `rules` ({column:
    fixed weight}), `irl.girl.recover_split` (the rule terms fixed, the style terms by NNLS);
    per-episode scores (an MLP's every parameter) by `irl.girl_accumulated.recover_accumulated`."""
    arrays = (inputs.scores, inputs.features, gamma)
    options = {"groups": inputs.groups, "n_bootstrap": n_bootstrap, "seed": seed, **options}
    dense = isinstance(inputs.scores, np.ndarray)
    if rules and not dense:
        raise ValueError("the split between rules and style needs dense scores (last_layer)")
    if rules:
        return recover_split(*arrays, rules, mask=inputs.mask, **options)
    if dense:
        return recover(*arrays, mask=inputs.mask, **options)
    return recover_accumulated(*arrays, inputs.mask, **options)


def bootstrap_refit(
    demos: DemoSet,
    feature_set: str,
    fit_on: str = "good",
    n_bootstrap: int = 100,
    seed: int = 0,
    config: RewardConfig = DEFAULT_REWARD_CONFIG,
    gamma: float = GIRL_GAMMA,
    policy_class: ExpertClass = LINEAR,
    parameters: PolicyParameters = LAST_LAYER,
    **options,
) -> np.ndarray:
    """5 %–95 % bounds (q, 2) of ω over episode resamples that also refit θ_E on each resample.

    The fixed-θ_E bootstrap of `recover` holds the expert's policy at its full-data fit and so
    understates the uncertainty: θ_E is itself estimated from the same episodes. Each refit is in
    `policy_class`, the class of the expert whose ω is bootstrapped.
    """
    from irl.expert_fit import fit_expert

    episodes, trajectories = list(demos.episodes()), demos.trajectories()
    rng = np.random.default_rng(seed)
    weights = []
    for _ in range(n_bootstrap):
        sample = rng.integers(0, len(episodes), len(episodes))
        rows = [episodes[i] for i in sample]
        resampled = DemoSet(pd.concat(rows, ignore_index=True), demos.meta)
        policy = fit_expert(resampled, fit_on, policy_class=policy_class).policy
        chosen = [trajectories[i] for i in sample]
        inputs = inputs_from_episodes(chosen, policy, feature_set, config, gamma, parameters)
        weights.append(fit_girl(inputs, gamma, **options).weights)
    return np.percentile(np.array(weights), [5.0, 95.0], axis=0).T


def fit_reward(
    demos_path: Path, policy_path: Path | None, settings: GirlSettings, workers: int
) -> dict[str, Any]:
    """GIRL's `girl.json` for the demonstrations at `demos_path` and the expert at `policy_path`
    (None: θ_E fitted on the good episodes)."""
    from irl.expert_fit import fit_expert

    demos = DemoSet.load(demos_path)
    check_recorded_scenario(demos_path, demos.meta)
    policy = load_gaussian_policy(policy_path) if policy_path else fit_expert(demos).policy
    try:
        config = demo_constants(demos, settings.constants)
    except InputError as error:
        raise InputError(f"{demos_path}: {error}") from None
    with make_pool(workers if settings.source == "rollouts" else 0) as pool:
        inputs = girl_inputs(
            demos, policy, settings.features, settings.source, config, pool=pool, seed=settings.seed,
            parameters=PolicyParameters(settings.parameters),
        )  # fmt: skip
    start = time.perf_counter()
    result = fit_girl(
        inputs, GIRL_GAMMA, settings.bootstrap, settings.seed, settings.rule_columns(),
        estimator=settings.estimator,
    )  # fmt: skip
    summary = girl_summary(result, inputs, settings, time.perf_counter() - start, config)
    if settings.bootstrap_mode == "full" and settings.bootstrap > 0:
        fit_on = policy.info.get("fit_on", "good")
        bounds = bootstrap_refit(
            demos, settings.features, fit_on, settings.bootstrap, settings.seed, config,
            policy_class=ExpertClass.of(policy), estimator=settings.estimator,
            rules=settings.rule_columns(),
            parameters=PolicyParameters(settings.parameters),
        )  # fmt: skip
        summary["intervals"] = bounds.tolist()
        summary["bootstrap_mode"] = "full: θ_E refitted on each resample"
    summary["demos"] = str(demos_path)
    summary["policy"] = str(policy_path) if policy_path else "fitted on the good episodes"
    return summary


def girl_summary(
    result: GirlResult,
    inputs: GirlInputs,
    settings: GirlSettings,
    seconds: float,
    config: RewardConfig = DEFAULT_REWARD_CONFIG,
) -> dict[str, Any]:
    """GIRL's result and how it was obtained: the `girl.json` that REINFORCE and DDPG read (weights keyed
    by term name, the list of terms, the rule weights and the objective, the reward constants `config`
    the features were computed with)."""
    singular = result.singular_values
    terms = terms_of(settings.features)
    spec = settings.features
    return {
        "weights": dict(zip(terms, result.weights.tolist(), strict=True)),
        "terms": list(terms),
        "rules": dict(settings.rules),
        "objective": OBJECTIVE_SPLIT if settings.rules else OBJECTIVE_SIMPLEX,
        "intervals": None if result.intervals is None else result.intervals.tolist(),
        "column_norms": result.column_norms.tolist(),
        "dropped": [terms[i] for i in result.dropped],
        "singular_values": singular.tolist(),
        "conditioning": float(singular[-1] / singular[0]),
        "gradient_norm": result.gradient_norm,
        "on_vertex": bool(np.max(result.weights) > 0.999),
        "scale_free_residual": result.scale_free_residual,
        "scale_free_weights": dict(zip(terms, result.scale_free_weights.tolist(), strict=True)),
        "unpinned": unpinned(result, terms),
        "feature_set": spec if isinstance(spec, str) else list(spec),
        "reward_config": config.as_dict(),
        "constants": settings.constants,
        "source": settings.source,
        "estimator": settings.estimator,
        "parameters": settings.parameters,
        "gamma": GIRL_GAMMA,
        "bootstrap": settings.bootstrap,
        "bootstrap_mode": "fixed θ_E",
        "episodes": int(inputs.mask.shape[0]),
        "steps": int(inputs.mask.sum()),
        "seconds": seconds,
        "paper_weights": list(PAPER_WEIGHTS) if isinstance(spec, str) else None,  # the named sets
        # are the paper's three intentions (stop, speed, comfort); a list of terms has no reference
    }


def unpinned(result: GirlResult, terms: tuple[str, ...]) -> list[str]:
    """The terms whose weight the data do not determine: dropped (a Jacobian column ~0), or with a
    bootstrap interval wider than `PIN_WIDTH`. Their reported weight is not a measured preference."""
    names = [terms[i] for i in result.dropped]
    if result.intervals is not None:
        wide = result.intervals[:, 1] - result.intervals[:, 0] > PIN_WIDTH
        names += [name for name, w in zip(terms, wide, strict=True) if w and name not in names]
    return names


def girl_gamma(girl_json: Path) -> float:
    """The γ under which GIRL recovered the reward in `girl_json`."""
    try:
        return float(json.loads(girl_json.read_text())["gamma"])
    except (OSError, json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise InputError(f"{girl_json}: no GIRL discount factor gamma ({error!r})") from None


def format_girl(summary: dict[str, Any]) -> str:
    """GIRL's weights with intervals, column norms and conditioning, the paper's ω beside them, and
    warnings where the data pin ω only weakly."""
    features = summary["feature_set"]
    features = features if isinstance(features, str) else " + ".join(features)
    how = f"{features} features, {summary['source']} gradients, {summary['estimator']}"
    how += f", θ: {summary.get('parameters', 'last_layer')}"
    size = f"{summary['episodes']} episodes, {summary['steps']} steps"
    lines = [f"GIRL ({how}, γ {summary['gamma']}): {size}, {summary['seconds']:.2f} s"]
    lines.append(f"  objective {summary['objective']}")
    c = RewardConfig.from_dict(summary.get("reward_config", {}))
    lines.append(
        f"  constants {summary.get('constants', 'fixed')}: b_c {c.comfortable_decel:.3f} m/s², "
        f"d* {c.d_star:.3f} m, cruise share {c.cruise_share:.3f}"
    )
    lines.append(f"  {'term':13s} {'ω':>7s} {'5 %':>7s} {'95 %':>7s} {'|J col|':>8s} {'paper ω':>8s}")
    n = len(summary["weights"])
    intervals = summary["intervals"] or [[float("nan")] * 2] * n
    columns = (summary["column_norms"], summary["paper_weights"] or [float("nan")] * n)
    rows = zip(summary["weights"].items(), intervals, *columns, strict=True)
    for (name, weight), (low, high), norm, paper in rows:
        rule = " (rule)" if name in summary["rules"] else ""
        lines.append(f"  {name:13s} {weight:7.4f} {low:7.4f} {high:7.4f} {norm:8.4f} {paper:8.4f}{rule}")
    values = np.array2string(np.array(summary["singular_values"]), precision=3)
    lines.append(
        f"  ‖Jω‖ {summary['gradient_norm']:.3g}; singular values of the column-normalised J {values}"
    )
    lines.append(f"  conditioning σ_min/σ_max {summary['conditioning']:.3g}")
    free = " · ".join(f"{w:.3f}" for w in summary["scale_free_weights"].values())
    if summary["rules"]:
        lines.append(
            f"  scale-free residual ‖J_r w_r + J_s ω_s‖ / ‖J_r w_r‖ {summary['scale_free_residual']:.3f}"
            " (0: the style makes θ_E stationary, 1: no style helps)"
        )
    else:
        lines.append(
            f"  scale-free residual min ‖Ĵω‖ {summary['scale_free_residual']:.3f} at ω [{free}] "
            "(unit-norm columns; 0: some ω makes θ_E stationary, 1: none beats one feature)"
        )
    lines += [
        f"warning: the data cannot identify {name!r} (Jacobian column ~0): weight 0"
        for name in summary["dropped"]
    ]
    lines += [
        f"warning: the data do not pin the {name!r} weight (5–95 % interval wider than {PIN_WIDTH}): "
        "its value is not a measured preference"
        for name in summary["unpinned"]
        if name not in summary["dropped"]
    ]
    if summary["on_vertex"]:
        lines.append(
            "warning: the weights sit on a vertex of the simplex: one feature explains the gradient"
        )
    if summary["conditioning"] < 1e-2:
        lines.append("warning: poor conditioning: the data pin some direction of ω only weakly")
    return "\n".join(lines)
