"""Multi-intent GIRL where an intention is its reward's constants and its ω: (c_k, ω_k).

The reward's constants (`RewardConfig`: b_c the comfortable deceleration m/s², d* the stop gap m, k the
cruise share of the limit) are the demonstrator's own (`irl.demo_constants`); with one fixed set for
every driver, the braking level that tells the styles apart sits in no feature. Here each intention
carries its own, measured from its members' demonstrations, and its ω is GIRL's under them:

    M-step: α_k = mean_i z_ik;
            c_k = the constants over the members' good stopped episodes (b_c, k their medians, d*
                  their mean), episode e of driver i weighted z_ik / E_i
                  (`irl.demo_constants.constants_of`), snapped to `RESOLUTION` so that the
                  drivers' Jacobians under c_k are computed once per value;
            ω_k = argmin_{ω ∈ Δ} Σ_i z_ik L_i(ω; c_k)   (the simplex grid of `irl.multi_intent`),
    E-step: z_ik ∝ α_k p_ik,

L_i(ω; c) the Mahalanobis statistic of `irl.multi_intent.statistic` on driver i's Jacobian Ĵ_i(c),
the same rollouts and scores with the features recomputed under c (`irl.driver_gradients.terms_under`),
divided by the over-dispersion φ of the set under the pooled constants. Three likelihoods p_ik:

- `girl`: Σ-GIRL's, log p_ik = −½ L_i(ω_k; c_k) / φ. Under its null (π_θi optimal for r_{c,ω})
  L_i ~ χ²_{d−q+1} whatever c, so comparing it across intentions of different constants compares
  how well each (c, ω) explains the driver's expert, the test Σ-GIRL's E-step makes. Measured, it
  does not pick the constants (docs/multi_intent.md#why-girls-likelihood-cannot-pick-the-constants);
- `girl+constants`: the same times a Gaussian on the driver's own measured constants ĉ_i (over
  its episodes, `constants_of`), log p_ik += log N(ĉ_i; c_k, diag s²) over the r constants the
  feature set reads (`constants_read`), s² the pooled within-intention variance of ĉ_i (tied over
  k, floored at `RESOLUTION`²). The constants are part of the intention, and the demonstrations
  observe them directly: this is the likelihood of both halves of the data each intention explains
  (departure from Σ-GIRL, whose intention is ω alone: docs/departures.md);
- `constants`: the Gaussian alone, ω_k still GIRL's under c_k: the membership from the constants
  (bench/multi_intent_constants_constants.md);
- `girl-pooled+constants`: the Gaussian times Σ-GIRL's likelihood of each driver's Jacobian under
  one set of constants for every intention, the pooled ones c₀ (every driver's responsibility 1):
  log p_ik = −½ L_i(ω⁰_k; c₀) / φ + log N(ĉ_i; c_k, diag s²), ω⁰_k = argmin_ω Σ_i z_ik L_i(ω; c₀).
  Ĵ_i(c) is a different random variable under each c, so `girl+constants` compares densities of
  different data across intentions (measured: its K = 5 on seeds 1 and 2; on seed 1 a fourth
  intention gains GIRL's part +19.9 in ℓ, the Gaussian's +0.6, bench/multi_intent_ablation.md);
  here both factors are densities of the same data (Ĵ_i(c₀), ĉ_i) under every intention, a
  mixture likelihood proper to the quasi-likelihood's φ. ω⁰_k is the mixture's parameter; the
  intention's reward is still ω_k, GIRL's under its own c_k on its members
  (bench/multi_intent_constants_girl_pooled_constants.md).

The c_k step is a robust statistic, not the likelihood's argmax, so this is a generalised EM: ℓ is
tracked and the best iterate kept. K is given, or chosen over K = 1..K_max by BIC = −2ℓ + p log n or
ICL = BIC + 2 Σ_ik −z_ik log z_ik (Biernacki, Celeux & Govaert 2000), n the drivers and
p = K (q − 1) + r K + (K − 1) (+ r for s² under the three with the Gaussian; under
`girl-pooled+constants` the K (q − 1) are ω⁰_k's, ω_k being derived from the members and c_k).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.special import logsumexp

from irl.demo_constants import MEASURED, constants_of
from irl.driver_gradients import DriverTerms, terms_under
from irl.multi_intent import (
    DriverGradient,
    dispersion,
    driver_gradient,
    rule_grid,
    scaled,
    simplex_grid,
    statistic,
)
from irl.reward_config import DEFAULT_REWARD_CONFIG, RewardConfig
from irl.reward_terms import terms_of

RESOLUTION = np.array([0.1, 0.2, 0.01])
"""The step (b_c m/s², d* m, k) each intention's constants are snapped to: well below the styles'
gaps (b_c 1.6 / 2.2 / 3.4 m/s², k 0.87 / 0.95 / 1.02: docs/multi_intent.md), and each term's column
of the Jacobians is computed once per snapped value."""
LIKELIHOODS = ("girl", "girl+constants", "constants", "girl-pooled+constants")
CRITERIA = ("BIC", "ICL")
EM_ITERATIONS = 30
"""Most EM steps per start; it stops sooner when the memberships and constants repeat."""
STARTS = 4
"""EM starts per K: the constants' farthest drivers, 2 random drivers, Σ-GIRL's grid EM (`starts`)."""


@dataclass(frozen=True, eq=False)
class IntentUnit:
    """One driver: its GIRL unit (`DriverTerms`) and the constants' values (E, 3) of its good stopped
    demonstrations (`irl.demo_constants.episode_constants`)."""

    terms: DriverTerms
    constants: np.ndarray


class _Recorder:
    """A `RewardConfig` stand-in that records the fields a term's formula reads."""

    def __init__(self, config: RewardConfig) -> None:
        self.config, self.read = config, set()

    def __getattr__(self, name: str) -> float:
        self.read.add(name)
        return getattr(self.config, name)


@functools.cache
def constants_read(term: str) -> tuple[str, ...]:
    """The `MEASURED` a term's value and tail read: found by evaluating it once on a recording
    config (a term's column of Ĵ_i changes with no other constant)."""
    from irl.reward_terms import TERMS, State

    recorder = _Recorder(DEFAULT_REWARD_CONFIG)
    TERMS[term].value(State(*np.ones((6, 1))), recorder)
    return tuple(name for name in MEASURED if name in recorder.read)


@dataclass(eq=False)
class Gradients:
    """Each driver's terms, `DriverGradient` and statistic table on the grid (n, M) under a set of
    constants. GIRL's terms are column by column in the features (each column's baseline is its own,
    `irl.girl.episode_terms`), so term j's column (N_i, d) is computed once per value of the
    constants j reads (`constants_read`) and shared by every config that agrees on them. `free`:
    the free parameters of one ω on the grid (q − 1 on the simplex, the style terms' count under
    rules)."""

    units: list[IntentUnit]
    feature_set: str | tuple[str, ...]
    grid: np.ndarray
    phi: float = 1.0
    free: int | None = None
    _columns: dict = field(default_factory=dict)
    _cache: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.free is None:
            self.free = self.grid.shape[1] - 1

    @functools.cached_property
    def pooled(self) -> RewardConfig:
        """The pooled constants: every driver's responsibility 1 (`intention_constants`)."""
        return intention_constants(self.units, np.ones(len(self.units)))

    @functools.cached_property
    def read(self) -> np.ndarray:
        """Indices into `MEASURED` of those the feature set's terms read: the intention's constants
        (one no term reads does not change its reward)."""
        read = {name for term in terms_of(self.feature_set) for name in constants_read(term)}
        return np.array([i for i, name in enumerate(MEASURED) if name in read], dtype=int)

    def of(self, config: RewardConfig) -> tuple[list[np.ndarray], list[DriverGradient], np.ndarray]:
        """(terms (N_i, d, q) per driver, their φ-scaled gradients, L table (n, M)) under `config`."""
        key = measured_key(config)
        if key not in self._cache:
            columns = [self._column(term, config) for term in terms_of(self.feature_set)]
            terms = [np.stack([column[i] for column in columns], axis=2) for i in range(len(self.units))]
            drivers = scaled([driver_gradient(t) for t in terms], self.phi)
            self._cache[key] = (terms, drivers, statistic(drivers, self.grid))
        return self._cache[key]

    def _column(self, term: str, config: RewardConfig) -> list[np.ndarray]:
        """Term `term`'s column (N_i, d) of every driver's terms under `config`."""
        key = (term, *(getattr(config, name) for name in constants_read(term)))
        if key not in self._columns:
            self._columns[key] = [terms_under(u.terms, (term,), config)[:, :, 0] for u in self.units]
        return self._columns[key]


@dataclass(frozen=True, eq=False)
class IntentFit:
    """One fit: each intention's constants (K RewardConfig) and ω (K, q), priors (K,),
    responsibilities (n, K), ℓ, the criterion's value, the EM iterations, φ and the likelihood."""

    configs: tuple[RewardConfig, ...]
    weights: np.ndarray
    priors: np.ndarray
    responsibilities: np.ndarray
    log_likelihood: float
    criterion: float
    iterations: int
    dispersion: float
    likelihood: str


def driver_constants(units: list[IntentUnit]) -> np.ndarray:
    """(n, 3) each driver's own measured constants ĉ_i (`MEASURED` order, unsnapped)."""
    return np.array([measured_key(constants_of(u.constants)) for u in units])


def intention_constants(units: list[IntentUnit], responsibility: np.ndarray) -> RewardConfig:
    """c_k: the constants (`constants_of`) over every driver's episodes, driver i's E_i episodes weighted
    z_ik / E_i each (so each driver counts by its responsibility, not its episode count), snapped
    to `RESOLUTION`."""
    values = np.concatenate([u.constants for u in units])
    weights = np.concatenate([np.full(len(u.constants), z / len(u.constants))
                              for u, z in zip(units, responsibility, strict=True)])  # fmt: skip
    measured = np.array(measured_key(constants_of(values, weights)))
    snapped = (np.round(measured / RESOLUTION) * RESOLUTION).round(6)
    return replace(DEFAULT_REWARD_CONFIG, **dict(zip(MEASURED, snapped.tolist(), strict=True)))


def pooled_gradients(
    units: list[IntentUnit], feature_set: str | tuple[str, ...], rules: dict[int, float] | None = None
) -> Gradients:
    """The `Gradients` cache, with φ (`irl.multi_intent.dispersion`) from the drivers' Jacobians
    under the pooled constants (every driver's responsibility 1); ω on the simplex, or with `rules`
    ({column: fixed weight}) on `irl.multi_intent.rule_grid`."""
    q = len(terms_of(feature_set))
    grid = rule_grid(q, rules) if rules else simplex_grid(q)
    free = q - len(rules) if rules else None  # None: the simplex's q − 1 (`Gradients.free`)
    unscaled = Gradients(units, feature_set, grid)
    _, drivers, _ = unscaled.of(unscaled.pooled)
    return Gradients(units, feature_set, grid, dispersion(drivers, grid), free=free)


def log_densities(
    gradients: Gradients, configs: list[RewardConfig], weights_index: np.ndarray,
    own: np.ndarray, responsibilities: np.ndarray, likelihood: str,
) -> np.ndarray:  # fmt: skip
    """(n, K) log p_ik of each driver under each intention (module docstring), ω_k given by its grid
    index; `own` (n, 3) the drivers' ĉ_i, `responsibilities` (n, K) for the tied s² (and, under
    `girl-pooled+constants`, the M-step of ω⁰_k on the pooled constants' table)."""
    if likelihood == "girl-pooled+constants":
        table = gradients.of(gradients.pooled)[2]  # (n, M)
        girl = -0.5 * table[:, np.argmin(responsibilities.T @ table, axis=1)]
    else:
        girl = np.column_stack([-0.5 * gradients.of(c)[2][:, j]
                                for c, j in zip(configs, weights_index, strict=True)])  # fmt: skip
    if likelihood == "girl":
        return girl
    read = gradients.read
    means = np.array([measured_key(c) for c in configs])[:, read]  # (K, r)
    squared = (own[:, None, read] - means[None, :, :]) ** 2  # (n, K, r)
    spread = np.einsum("nk,nkc->c", responsibilities, squared) / len(own)
    spread = np.maximum(spread, RESOLUTION[read] ** 2)
    gauss = -0.5 * np.sum(squared / spread + np.log(2.0 * np.pi * spread), axis=2)
    return gauss if likelihood == "constants" else girl + gauss


def em_constants(
    gradients: Gradients, own: np.ndarray, start: np.ndarray, likelihood: str
) -> tuple[list[RewardConfig], np.ndarray, np.ndarray, np.ndarray, float, int]:
    """The generalised EM of the module docstring from responsibilities `start` (n, K): the best
    iterate's (constants, ω grid indices (K,), α (K,), z (n, K), ℓ, iterations run)."""
    z, best, previous = start, None, None
    for iteration in range(1, EM_ITERATIONS + 1):
        priors = np.maximum(z.mean(axis=0), 1e-12)
        configs = [intention_constants(gradients.units, z[:, c]) for c in range(z.shape[1])]
        index = np.array([np.argmin(z[:, c] @ gradients.of(cfg)[2]) for c, cfg in enumerate(configs)])
        logits = np.log(priors) + log_densities(gradients, configs, index, own, z, likelihood)
        ell = float(np.sum(logsumexp(logits, axis=1)))
        z = np.exp(logits - logsumexp(logits, axis=1, keepdims=True))
        if best is None or ell > best[4]:
            best = (configs, index, priors, z, ell, iteration)
        state = (tuple(z.argmax(axis=1)), tuple(measured_key(c) for c in configs))
        if state == previous:
            break
        previous = state
    return (*best[:5], iteration)


def measured_key(config: RewardConfig) -> tuple[float, ...]:
    """The intention's constants (b_c, d*, k) of a config."""
    return tuple(getattr(config, name) for name in MEASURED)


def starts(own: np.ndarray, table: np.ndarray, k: int, seed: int) -> list[np.ndarray]:
    """`STARTS` hard starts (n, K): the K drivers farthest apart in their standardised constants,
    then K random drivers, every driver with its nearest (by the constants); and the posterior of
    Σ-GIRL's grid EM under the pooled constants from its fixed start (`irl.multi_intent._spread`, on
    `table` (n, M))."""
    from irl.multi_intent import _em_on_grid, _spread, posterior

    x = (own - own.mean(axis=0)) / np.maximum(own.std(axis=0), 1e-12)  # (n, 3)
    rng = np.random.default_rng(seed)
    chosen = [int(np.argmax(np.linalg.norm(x, axis=1)))]
    while len(chosen) < k:
        chosen.append(int(np.argmax(np.min(np.linalg.norm(x[:, None] - x[chosen][None], axis=2), 1))))
    seeds = [np.array(chosen)] + [rng.choice(len(x), k, replace=False) for _ in range(STARTS - 2)]
    out = [np.eye(k)[np.argmin(np.linalg.norm(x[:, None] - x[s][None], axis=2), axis=1)] for s in seeds]
    indices, priors, _, _ = _em_on_grid(table, table.argmin(axis=1)[_spread(table, k)])
    return [*out, posterior(table, indices, priors)]


def fit_k(
    gradients: Gradients, own: np.ndarray, k: int, likelihood: str, criterion: str, seed: int = 0
) -> IntentFit:
    """The best-ℓ EM over `starts` with K = k intentions, scored by `criterion`."""
    table = gradients.of(gradients.pooled)[2]
    best = None
    for start in starts(own, table, k, seed):
        fit = em_constants(gradients, own, start, likelihood)
        if best is None or fit[4] > best[4]:
            best = fit
    configs, index, priors, z, ell, iterations = best
    n, free = len(own), gradients.free
    r = len(gradients.read)
    parameters = k * free + r * k + (k - 1) + (r if likelihood != "girl" else 0)
    value = -2.0 * ell + parameters * np.log(n)
    if criterion == "ICL":
        value += 2.0 * float(-np.sum(z * np.log(np.maximum(z, 1e-300))))
    return IntentFit(tuple(configs), gradients.grid[index], priors, z, ell, float(value), iterations,
                     gradients.phi, likelihood)  # fmt: skip


def select_intentions(
    units: list[IntentUnit],
    feature_set: str | tuple[str, ...],
    k_max: int,
    k: int | None = None,
    likelihood: str = "girl+constants",
    criterion: str = "BIC",
    seed: int = 0,
    rules: dict[int, float] | None = None,
) -> tuple[IntentFit, dict[int, float], Gradients]:
    """The fit with K given, or with the lowest `criterion` over K = 1..k_max; each K's value; and
    the gradients' cache (for the intervals). `rules`: {column: fixed weight} (`pooled_gradients`)."""
    if likelihood not in LIKELIHOODS or criterion not in CRITERIA:
        raise ValueError(f"likelihood {likelihood!r} / criterion {criterion!r}: expected one of "
                         f"{LIKELIHOODS} / {CRITERIA}")  # fmt: skip
    gradients = pooled_gradients(units, feature_set, rules)
    own = driver_constants(units)
    candidates = [k] if k is not None else range(1, min(k_max, len(units)) + 1)
    fits = {c: fit_k(gradients, own, c, likelihood, criterion, seed) for c in candidates}
    chosen = min(fits, key=lambda c: fits[c].criterion)
    return fits[chosen], {c: f.criterion for c, f in fits.items()}, gradients


def intention_intervals(
    fit: IntentFit, gradients: Gradients, resamples: int, seed: int = 0
) -> np.ndarray:
    """5–95 % intervals (K, q, 2) of each ω_k, `irl.multi_intent.bootstrap_weights` on the drivers'
    terms under that intention's own constants (memberships held)."""
    from irl.multi_intent import Mixture, bootstrap_weights

    out = []
    for c, config in enumerate(fit.configs):
        terms = gradients.of(config)[0]
        one = Mixture(fit.weights[c : c + 1], fit.priors[c : c + 1], fit.responsibilities[:, c : c + 1],
                      fit.log_likelihood, fit.criterion, fit.iterations, fit.dispersion)  # fmt: skip
        out.append(bootstrap_weights(terms, one, resamples, seed, gradients.grid)[0])
    return np.array(out)
