"""`apprentice irl policy|fit`: the expert's policy by maximum likelihood, and GIRL's reward weights."""

from __future__ import annotations

import argparse
from pathlib import Path

from apprentice.cli.flag_types import in_range, workers
from apprentice.cli.json_output import add_json_flag
from irl.demo_constants import CONSTANTS
from irl.policy_io import POLICY_CLASSES
from irl.policy_parameters import PARAMETER_SETS
from irl.reward_terms import FEATURE_SETS, TERMS, check_feature_set
from sumo_net.errors import InputError
from sumo_net.files import write_json
from sumo_net.ranges import BOOTSTRAP_RESAMPLES, SEED


def _policy(args: argparse.Namespace) -> None:
    from irl.expert_fit import fit_checked_expert
    from irl.policy_features import NAMES
    from irl.policy_io import ExpertClass

    kind = ExpertClass(args.policy_class, seed=args.seed)
    expert = fit_checked_expert(args.demos, args.fit_on, args.workers, policy_class=kind)
    expert.policy.save(args.out)
    fit, policy = expert.fit, expert.policy
    print(
        f"expert policy fitted on the {args.fit_on} episodes of {args.demos}: {fit.episodes} episodes, "
        f"{fit.rows} rows ({fit.censored} at a clip bound, censored)"
    )
    print(f"  log-likelihood {fit.log_likelihood:.1f}   R² {fit.r2:.4f}   σ {policy.sigma:.4f}")
    if kind.policy == "linear":
        for name, weight in zip(NAMES, policy.theta, strict=True):
            print(f"  θ {name:22s} {weight:+.4f}")
    else:
        print(f"  MLP, hidden layers {kind.hidden}, {policy.info['steps']} Adam steps (early stopping)")
    print("stop check (the deterministic mean, the paper's step 5):")
    print(expert.check.to_string(index=False, float_format=lambda x: f"{x:.2f}"))
    verdict = "passes" if expert.passes else "FAILS (not every start is a success)"
    print(f"the check {verdict}; wrote {args.out}")


def _fit(args: argparse.Namespace) -> dict:
    from irl.reward_fit import GirlSettings, fit_reward, format_girl

    settings = GirlSettings(
        args.features, args.source, args.estimator, args.bootstrap, args.seed, args.bootstrap_mode,
        args.rules, args.parameters, args.constants,
    )  # fmt: skip
    summary = fit_reward(args.demos, args.policy, settings, args.workers)
    write_json(args.out, summary)
    print(format_girl(summary))
    print(f"wrote {args.out}")
    return summary


def _cluster(args: argparse.Namespace) -> None:
    from irl.intent_fit import ClusterSettings, cluster, format_intentions

    settings = ClusterSettings(
        args.features, args.source, args.rollouts, args.k, args.k_max, args.bootstrap, args.seed,
        args.constants, args.likelihood, args.criterion, args.rules,
    )  # fmt: skip
    summary = cluster(args.demos, settings, args.workers)
    summary["demos"] = str(args.demos)
    write_json(args.out, summary)
    print(format_intentions(summary))
    print(f"wrote {args.out}")


def _intention(args: argparse.Namespace) -> None:
    from irl.intent_fit import export_intention

    drivers = export_intention(args.intentions, args.k, args.demos, args.run_dir)
    print(
        f"wrote {args.run_dir}/girl.json and demos.csv (intention {args.k}: drivers "
        f"{', '.join(drivers)}); train on it: apprentice train policy --run {args.run_dir}, then "
        f"apprentice train reinforce --run {args.run_dir}"
    )


def feature_spec(text: str) -> str | tuple[str, ...]:
    """The argparse `type` of `--features`: a feature set's name, or term names joined by commas."""
    try:
        return check_feature_set(text if text in FEATURE_SETS else tuple(text.split(",")))
    except InputError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def rule_weights(text: str) -> dict[str, float]:
    """The argparse `type` of `--rules`: `term=weight` pairs joined by commas, e.g. stop=1,overspeed=20
    (checked against the feature set by `GirlSettings`)."""
    rules = {}
    for pair in text.split(","):
        name, _, weight = pair.partition("=")
        try:
            rules[name.strip()] = float(weight)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected term=weight, got {pair!r}") from None
    return rules


def add_commands(irl_commands) -> None:
    """Register `policy` and `fit` on the `irl` command's sub-parsers."""
    policy = irl_commands.add_parser("policy", help="fit the expert's Gaussian policy (MLE)")
    policy.add_argument("--demos", type=Path, required=True, help="demonstration CSV")
    policy.add_argument("--out", type=Path, required=True, help="expert_policy.npz to write")
    policy.add_argument(
        "--fit-on",
        choices=["good", "all"],
        default="good",
        help="episodes to fit on (default good: the fit on all fails the stop check, see README)",
    )
    policy.add_argument(
        "--class", dest="policy_class", choices=POLICY_CLASSES, default="linear",
        help="policy class (default linear, the paper's; mlp: a small network, irl/mlp_policy.py)",
    )  # fmt: skip
    policy.add_argument("--seed", type=in_range(SEED), default=0, help="the MLP fit's seed")
    policy.add_argument(
        "--workers", type=workers(), default=2, help="rollout worker processes (0: in this one)"
    )
    policy.set_defaults(run=_policy)
    _add_fit(irl_commands)
    _add_cluster(irl_commands)


def _add_cluster(irl_commands) -> None:
    """Register `cluster` (multi-intent GIRL over the drivers of a set) on the `irl` sub-parsers."""
    from irl.intent_fit import DRIVER_ROLLOUTS, INTENTION_INDEX, INTENTIONS, K_MAX

    cluster = irl_commands.add_parser(
        "cluster", help="find the intentions of a set's drivers (Σ-GIRL's EM, no style labels)"
    )
    cluster.add_argument("--demos", type=Path, required=True, help="demonstration CSV with drivers")
    cluster.add_argument(
        "--features", type=feature_spec, default="smooth",
        help="reward features: a set's name or terms joined by commas (default smooth)",
    )  # fmt: skip
    cluster.add_argument(
        "--source", choices=["demos", "rollouts"], default="rollouts",
        help="each driver's gradient source (default rollouts of its expert)",
    )  # fmt: skip
    cluster.add_argument(
        "--rollouts", type=in_range(DRIVER_ROLLOUTS), default=100,
        help="rollouts of each driver's expert (default 100)",
    )  # fmt: skip
    cluster.add_argument(
        "--k", type=in_range(INTENTIONS), help="the number of intentions (default: chosen by BIC)"
    )
    cluster.add_argument(
        "--k-max", type=in_range(INTENTIONS), default=K_MAX, help="largest K that BIC tries"
    )
    cluster.add_argument(
        "--bootstrap", type=in_range(BOOTSTRAP_RESAMPLES), default=100,
        help="bootstrap resamples of each driver's episodes for the intervals",
    )  # fmt: skip
    _add_intention_constants(cluster)
    cluster.add_argument("--seed", type=in_range(SEED), default=0, help="seed of rollouts and bootstrap")
    cluster.add_argument(
        "--workers", type=workers(), default=2, help="rollout worker processes (0: in this one)"
    )
    cluster.add_argument("--out", type=Path, required=True, help="intentions.json to write")
    cluster.set_defaults(run=_cluster)
    intention = irl_commands.add_parser(
        "intention", help="one intention of `irl cluster` as a run's girl.json and demos.csv"
    )
    intention.add_argument("--intentions", type=Path, required=True, help="intentions.json")
    intention.add_argument(
        "--k", type=in_range(INTENTION_INDEX), required=True, help="which intention (0, 1, …)"
    )
    intention.add_argument("--demos", type=Path, required=True, help="the clustered demonstrations")
    intention.add_argument(
        "--run", dest="run_dir", type=Path, required=True, help="run folder to write into"
    )
    intention.set_defaults(run=_intention)


def _add_intention_constants(cluster) -> None:
    """`irl cluster`'s options for intentions with their own constants (`irl.multi_intent_constants`)."""
    from irl.intent_fit import INTENTION_CONSTANTS
    from irl.multi_intent_constants import CRITERIA, LIKELIHOODS

    cluster.add_argument(
        "--constants", choices=INTENTION_CONSTANTS, default="fixed",
        help="fixed: every intention on the default constants; intention: each its own b_c, d*, cruise "
        "share, measured from its drivers' demonstrations (docs/multi_intent.md)",
    )  # fmt: skip
    cluster.add_argument(
        "--likelihood", choices=LIKELIHOODS, default="girl",
        help="with --constants intention: Σ-GIRL's (girl), with the drivers' measured constants "
        "(girl+constants), those alone (constants), or the constants with Σ-GIRL's on the pooled "
        "constants' Jacobians, the same data for every intention (girl-pooled+constants)",
    )  # fmt: skip
    cluster.add_argument(
        "--rules", type=rule_weights, default={},
        help="with --constants intention: rule terms' fixed weights shared by every intention, e.g. "
        "stop=1,overspeed_linear=2; GIRL then recovers the other terms' (docs/multi_intent.md)",
    )  # fmt: skip
    cluster.add_argument(
        "--criterion", choices=CRITERIA, default="BIC", help="with --constants intention: K's criterion"
    )


def _add_fit(irl_commands) -> None:
    """Register `fit` on the `irl` command's sub-parsers."""
    fit = irl_commands.add_parser("fit", help="recover the reward weights ω with GIRL")
    fit.add_argument("--demos", type=Path, required=True, help="demonstration CSV")
    fit.add_argument("--policy", type=Path, help="expert_policy.npz (default: fit on the good episodes)")
    fit.add_argument(
        "--features",
        type=feature_spec,
        default="smooth",
        help=f"reward features: a set ({', '.join(FEATURE_SETS)}; default smooth: the paper's hinges "
        f"are 0 on good driving, see README) or terms joined by commas ({', '.join(TERMS)})",
    )
    fit.add_argument(
        "--rules", type=rule_weights, default={},
        help="rule terms' fixed weights, e.g. stop=1,overspeed=20: GIRL then recovers only the other "
        "terms' weights (non-negative least squares); default none: GIRL's simplex problem",
    )  # fmt: skip
    fit.add_argument(
        "--source",
        choices=["demos", "rollouts"],
        default="rollouts",
        help="gradient source (default rollouts): fresh rollouts of the expert policy (on-policy), or "
        "the recorded demonstrations (the paper's batch setting, off-policy for a SUMO driver)",
    )
    fit.add_argument(
        "--estimator",
        choices=["gpomdp", "reinforce"],
        default="gpomdp",
        help="policy-gradient estimator of GIRL's gradients (G(PO)MDP has the lower variance)",
    )
    fit.add_argument(
        "--bootstrap", type=in_range(BOOTSTRAP_RESAMPLES), default=100,
        help="bootstrap resamples over episodes",
    )  # fmt: skip
    fit.add_argument(
        "--bootstrap-mode",
        choices=["fixed", "full"],
        default="fixed",
        help="fixed: θ_E held at its fit; full: θ_E refitted on each resample (slower, wider, honest)",
    )
    fit.add_argument(
        "--parameters",
        choices=list(PARAMETER_SETS),
        default="last_layer",
        help="an MLP expert's parameters the Jacobian is over: its last layer or all of them",
    )
    fit.add_argument(
        "--constants",
        choices=list(CONSTANTS),
        default="fixed",
        help="the reward's b_c, d*, cruise share: fixed (the normal driver's) or measured from the "
        "good demonstrations (medians of peak braking and cruise/limit, mean stop distance)",
    )
    fit.add_argument("--seed", type=in_range(SEED), default=0, help="seed of the rollouts and bootstrap")
    fit.add_argument(
        "--workers", type=workers(), default=2, help="rollout worker processes (0: in this one)"
    )
    fit.add_argument("--out", type=Path, required=True, help="girl.json to write")
    add_json_flag(fit, _fit)
