"""`apprentice irl policy|fit`: the expert's policy by maximum likelihood, and GIRL's reward weights."""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sumo_net.errors import InputError
from sumo_net.files import write_json


def _policy(args: argparse.Namespace) -> None:
    from irl.demos.dataset import DemoSet
    from irl.expert_fit import check_passes, fit_expert, stop_check
    from irl.policy_features import NAMES
    from sumo_net.rollout import RolloutPool

    demos = DemoSet.load(args.demos)
    try:
        fit = fit_expert(demos, args.fit_on)
    except ValueError as error:
        raise InputError(f"{args.demos}: {error}") from None
    with RolloutPool(args.workers) as pool:
        check = stop_check(fit.policy, pool, scenario=demos.meta.get("scenario"))
    policy = replace(fit.policy, info={**fit.policy.info, "stop_check": check.to_dict(orient="records")})
    policy.save(args.out)
    print(
        f"expert policy fitted on the {args.fit_on} episodes of {args.demos}: {fit.episodes} episodes, "
        f"{fit.rows} rows ({fit.censored} at a clip bound, censored)"
    )
    print(f"  log-likelihood {fit.log_likelihood:.1f}   R² {fit.r2:.4f}   σ {policy.sigma:.4f}")
    for name, weight in zip(NAMES, policy.theta, strict=True):
        print(f"  θ {name:22s} {weight:+.4f}")
    print("stop check (deterministic θᵀφ(s), the paper's step 5):")
    print(check.to_string(index=False, float_format=lambda x: f"{x:.2f}"))
    verdict = "passes" if check_passes(check) else "FAILS (not every start is a success)"
    print(f"the check {verdict}; wrote {args.out}")


def girl_summary(
    result, inputs, features: str, source: str, estimator: str, bootstrap: int, seconds: float
) -> dict[str, Any]:
    """GIRL's result and how it was obtained, as the `girl.json` that REINFORCE and DDPG read."""
    from irl.girl_inputs import GIRL_GAMMA
    from irl.reward_features import DEFAULT_CONFIG, FEATURE_NAMES, PAPER_WEIGHTS

    singular = result.singular_values
    return {
        "weights": dict(zip(FEATURE_NAMES, result.weights.tolist(), strict=True)),
        "intervals": None if result.intervals is None else result.intervals.tolist(),
        "column_norms": result.column_norms.tolist(),
        "dropped": [FEATURE_NAMES[i] for i in result.dropped],
        "singular_values": singular.tolist(),
        "conditioning": float(singular[-1] / singular[0]),
        "gradient_norm": result.gradient_norm,
        "on_vertex": bool(np.max(result.weights) > 0.999),
        "feature_set": features,
        "reward_config": DEFAULT_CONFIG.as_dict(),
        "source": source,
        "estimator": estimator,
        "gamma": GIRL_GAMMA,
        "bootstrap": bootstrap,
        "episodes": int(inputs.mask.shape[0]),
        "steps": int(inputs.mask.sum()),
        "seconds": seconds,
        "paper_weights": list(PAPER_WEIGHTS),
    }


def print_girl(summary: dict[str, Any]) -> None:
    """GIRL's weights with intervals, column norms and conditioning, the paper's ω beside them."""
    how = f"{summary['feature_set']} features, {summary['source']} gradients, {summary['estimator']}"
    size = f"{summary['episodes']} episodes, {summary['steps']} steps"
    print(f"GIRL ({how}, γ {summary['gamma']}): {size}, {summary['seconds']:.2f} s")
    print(f"  {'feature':8s} {'ω':>7s} {'5 %':>7s} {'95 %':>7s} {'|J col|':>8s} {'paper ω':>8s}")
    intervals = summary["intervals"] or [[float("nan")] * 2] * len(summary["weights"])
    rows = zip(
        summary["weights"].items(),
        intervals,
        summary["column_norms"],
        summary["paper_weights"],
        strict=True,
    )
    for (name, weight), (low, high), norm, paper in rows:
        print(f"  {name:8s} {weight:7.4f} {low:7.4f} {high:7.4f} {norm:8.4f} {paper:8.4f}")
    values = np.array2string(np.array(summary["singular_values"]), precision=3)
    print(f"  ‖Jω‖ {summary['gradient_norm']:.3g}; singular values of the column-normalised J {values}")
    print(f"  conditioning σ_min/σ_max {summary['conditioning']:.3g}")
    for name in summary["dropped"]:
        print(f"warning: the data cannot identify {name!r} (Jacobian column ~0): weight 0")
    if summary["on_vertex"]:
        print("warning: the weights sit on a vertex of the simplex: one feature explains the gradient")
    if summary["conditioning"] < 1e-2:
        print("warning: poor conditioning: the data pin some direction of ω only weakly")


def _fit(args: argparse.Namespace) -> None:
    from irl.demos.dataset import DemoSet
    from irl.expert_fit import fit_expert
    from irl.girl_inputs import GIRL_GAMMA, fit_girl, girl_inputs
    from irl.policy import LinearGaussianPolicy
    from sumo_net.rollout import RolloutPool

    if args.bootstrap_mode == "full" and args.source != "demos":
        raise InputError(
            "--bootstrap-mode full refits θ_E on resampled demonstrations: use --source demos"
        )
    demos = DemoSet.load(args.demos)
    policy = LinearGaussianPolicy.load(args.policy) if args.policy else fit_expert(demos, "good").policy
    with RolloutPool(args.workers if args.source == "rollouts" else 0) as pool:
        inputs = girl_inputs(demos, policy, args.features, args.source, pool=pool, seed=args.seed)
    start = time.perf_counter()
    result = fit_girl(
        inputs, GIRL_GAMMA, n_bootstrap=args.bootstrap, seed=args.seed, estimator=args.estimator
    )
    summary = girl_summary(
        result,
        inputs,
        args.features,
        args.source,
        args.estimator,
        args.bootstrap,
        time.perf_counter() - start,
    )
    if args.bootstrap_mode == "full" and args.bootstrap > 0:
        from irl.girl_inputs import bootstrap_refit

        fit_on = policy.info.get("fit_on", "good")
        bounds = bootstrap_refit(
            demos, args.features, fit_on, args.bootstrap, args.seed, estimator=args.estimator
        )
        summary["intervals"] = bounds.tolist()
        summary["bootstrap_mode"] = "full: θ_E refitted on each resample"
    else:
        summary["bootstrap_mode"] = "fixed θ_E"
    summary["demos"] = str(args.demos)
    summary["policy"] = str(args.policy) if args.policy else "fitted on the good episodes"
    write_json(args.out, summary)
    print_girl(summary)
    print(f"wrote {args.out}")


def add_commands(irl_commands) -> None:
    """Register `policy` (and `fit`) on the `irl` command's sub-parsers."""
    policy = irl_commands.add_parser("policy", help="fit the expert's linear-Gaussian policy (MLE)")
    policy.add_argument("--demos", type=Path, required=True, help="demonstration CSV")
    policy.add_argument("--out", type=Path, required=True, help="expert_policy.npz to write")
    policy.add_argument(
        "--fit-on",
        choices=["good", "all"],
        default="good",
        help="episodes to fit on (default good: the fit on all fails the stop check, see README)",
    )
    policy.add_argument("--workers", type=int, default=2)
    policy.set_defaults(run=_policy)

    fit = irl_commands.add_parser("fit", help="recover the reward weights ω with GIRL")
    fit.add_argument("--demos", type=Path, required=True, help="demonstration CSV")
    fit.add_argument("--policy", type=Path, help="expert_policy.npz (default: fit on the good episodes)")
    fit.add_argument(
        "--features",
        choices=["paper", "smooth"],
        default="smooth",
        help="reward features (default smooth: the paper's hinges are 0 on good driving, see README)",
    )
    fit.add_argument(
        "--source",
        choices=["demos", "rollouts"],
        default="demos",
        help="gradient source: the recorded demonstrations, or fresh rollouts of the expert policy",
    )
    fit.add_argument("--estimator", choices=["gpomdp", "reinforce"], default="gpomdp")
    fit.add_argument("--bootstrap", type=int, default=100, help="bootstrap resamples over episodes")
    fit.add_argument(
        "--bootstrap-mode",
        choices=["fixed", "full"],
        default="fixed",
        help="fixed: θ_E held at its fit; full: θ_E refitted on each resample (slower, wider, honest)",
    )
    fit.add_argument("--seed", type=int, default=0)
    fit.add_argument("--workers", type=int, default=2)
    fit.add_argument("--out", type=Path, required=True, help="girl.json to write")
    fit.set_defaults(run=_fit)
