"""`apprentice irl cluster` on real mixed SUMO sets whose true styles are known (the `style` column,
which the clustering never reads), and its refusals: one line naming the file, exit code 2, nothing
written, before any expert is fitted."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from apprentice.report.intentions import intention_blocks
from irl.cluster_agreement import adjusted_rand_index
from irl.demos.dataset import DemoSet, sidecar_path
from irl.demos.generate import MixedSpec, generate_demos
from irl.reward import Reward
from tests.helpers import TINY, apprentice_here


def mixed_set(folder: Path, styles: tuple[str, ...], drivers: int, episodes: int, seed: int) -> Path:
    """A mixed SUMO set (styles × drivers × episodes, no bad episodes) written under `folder`."""
    out = folder / "mixed.csv"
    spec = MixedSpec(styles=styles, drivers=drivers, episodes=episodes, seed=seed)
    generate_demos(spec, 0, out, ["test"])
    return out


@pytest.fixture(scope="module")
def two_styles(tmp_path_factory) -> Path:
    """Aggressive and conservative drivers, 3 of each, 10 episodes each."""
    return mixed_set(tmp_path_factory.mktemp("two"), ("aggressive", "conservative"), 3, 10, 3)


def memberships(intentions: dict, demos: Path) -> tuple[list[int], list[str]]:
    """Each driver's intention and its true style (read here, for the test only)."""
    table = DemoSet.load(demos).episode_table()
    style = dict(zip(table["driver"].astype(str), table["style"], strict=True))
    return [d["intention"] for d in intentions["drivers"]], [
        style[d["driver"]] for d in intentions["drivers"]
    ]


def test_cluster_separates_two_known_styles(two_styles, tmp_path):
    out = tmp_path / "intentions.json"
    done = apprentice_here(
        "irl", "cluster", "--demos", two_styles, "--out", out, "--rollouts", "50", "--k", "2",
        "--bootstrap", "10", "--workers", "0",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    intentions = json.loads(out.read_text())
    assert intentions["k"] == 2 and intentions["criterion"] == "given"
    found, truth = memberships(intentions, two_styles)
    assert adjusted_rand_index(found, truth) == 1.0
    stop = [intentions["intentions"][f]["weights"]["stop"] for f in found]
    by_style = dict(zip(truth, stop, strict=True))
    assert by_style["aggressive"] > by_style["conservative"]  # as the labelled styles' ω
    for intention in intentions["intentions"]:
        assert np.isclose(sum(intention["weights"].values()), 1.0)
        for name, (low, high) in intention["intervals"].items():
            assert low - 0.01 <= intention["weights"][name] <= high + 0.01  # the grid's step
    assert "2 intentions (given)" in done.stdout and "constants fixed, likelihood girl\n" in done.stdout
    table, note = intention_blocks(out)  # the report's section
    assert len(table.frame) == 2 and "2 intentions (given) over 6 drivers" in note.text
    assert sorted(", ".join(table.frame["drivers"]).split(", ")) == sorted(truth_ids(two_styles))
    assert "absent" in intention_blocks(tmp_path / "none.json")[0].text


def truth_ids(demos: Path) -> list[str]:
    """The set's driver ids."""
    return sorted(set(DemoSet.load(demos).episode_table()["driver"].astype(str)))


@pytest.mark.slow
def test_cluster_finds_three_styles_with_k_by_bic(tmp_path):
    demos = mixed_set(tmp_path, ("normal", "aggressive", "conservative"), 6, 10, 0)
    out = tmp_path / "intentions.json"
    done = apprentice_here(
        "irl", "cluster", "--demos", demos, "--out", out, "--bootstrap", "0", "--workers", "2"
    )
    assert done.returncode == 0, done.stderr
    intentions = json.loads(out.read_text())
    found, truth = memberships(intentions, demos)
    assert intentions["criterion"] == "BIC" and intentions["k"] >= 2
    # what bench/multi_intent.md measures on every `smooth` seed: the aggressive drivers share one
    # intention, and the clustering is well above chance (ARI 0.49–0.79 there, 10 drivers a style)
    assert len({f for f, t in zip(found, truth, strict=True) if t == "aggressive"}) == 1
    assert adjusted_rand_index(found, truth) >= 0.3


def refused(tmp_path: Path, demos: Path, *extra: str) -> str:
    """Run the cluster command expecting a refusal: its one stderr line (exit 2, nothing written)."""
    out = tmp_path / "intentions.json"
    done = apprentice_here("irl", "cluster", "--demos", demos, "--out", out, "--workers", "0", *extra)
    assert done.returncode == 2, (done.stdout, done.stderr)
    assert not out.exists()
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr
    return lines[0]


def test_refuses_a_set_with_one_driver(two_styles, tmp_path):
    demos = DemoSet.load(two_styles)
    one = demos.select(demos.episode_table()["driver"].astype(str) == "3-0")
    path = tmp_path / "one.csv"
    one.save(path)
    assert "one driver (3-0)" in refused(tmp_path, path) and str(path) in refused(tmp_path, path)


def test_refuses_a_driver_with_a_single_episode(two_styles, tmp_path):
    demos = DemoSet.load(two_styles)
    table = demos.episode_table()
    keep = (table["driver"].astype(str) != "3-1") | (
        table["episode"] == table["episode"][table["driver"] == "3-1"].min()
    )
    path = tmp_path / "single.csv"
    demos.select(keep.to_numpy()).save(path)
    assert "driver 3-1 has a single episode" in refused(tmp_path, path)


def test_refuses_a_driver_with_no_good_episode(two_styles, tmp_path):
    demos = DemoSet.load(two_styles)
    rows = demos.rows.copy()
    mine = rows["driver"].astype(str) == "3-2"
    rows.loc[mine, "label"], rows.loc[mine, "bad_kind"] = "bad", "speeding"
    path = tmp_path / "bad_only.csv"
    DemoSet(rows, demos.meta).save(path)
    assert "driver 3-2 has no good episode" in refused(tmp_path, path)


def test_refuses_k_larger_than_the_drivers(two_styles, tmp_path):
    line = refused(tmp_path, two_styles, "--k", "7")
    assert "K = 7 intentions but the set has only 6 drivers" in line and str(two_styles) in line


def test_refuses_a_sidecar_whose_scenario_hash_does_not_match(two_styles, tmp_path):
    path = tmp_path / "moved.csv"
    path.write_text(two_styles.read_text())
    meta = json.loads(sidecar_path(two_styles).read_text())
    meta["scenario_hash"] = "0" * 64
    for road in meta.get("roads", []):
        road["scenario_hash"] = "0" * 64
    sidecar_path(path).write_text(json.dumps(meta))
    assert "changed since the set was recorded" in refused(tmp_path, path)


@pytest.mark.slow
def test_one_policy_per_intention_through_train(two_styles, tmp_path):
    """`irl intention` makes a run of each intention (its ω, its drivers' episodes); `train policy`
    and `train reinforce` then train on that intention's reward."""
    intentions = tmp_path / "intentions.json"
    done = apprentice_here(
        "irl", "cluster", "--demos", two_styles, "--out", intentions, "--rollouts", "10",
        "--k", "2", "--bootstrap", "0", "--workers", "0",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    config = tmp_path / "tiny.toml"
    config.write_text(TINY.replace('name = "tiny"', 'name = "tiny"\nworkers = 0'))
    summary = json.loads(intentions.read_text())
    for k, intention in enumerate(summary["intentions"]):
        run = tmp_path / f"intention_{k}"
        made = apprentice_here(
            "irl", "intention", "--intentions", intentions, "--k", k, "--demos", two_styles,
            "--run", run,
        )  # fmt: skip
        assert made.returncode == 0, made.stderr
        assert Reward.from_girl(run / "girl.json").weights.tolist() == list(
            intention["weights"].values()
        )
        drivers = set(DemoSet.load(run / "demos.csv").episode_table()["driver"].astype(str))
        assert drivers == set(intention["drivers"])
        for stage in ("policy", "reinforce"):
            trained = apprentice_here("train", stage, "--config", config, "--run", run)
            assert trained.returncode == 0, trained.stderr
        assert (run / "reinforce" / "reinforce_policy.npz").is_file()
    assert "no intention 9" in refused_intention(tmp_path, intentions, two_styles, 9)


def refused_intention(tmp_path: Path, intentions: Path, demos: Path, k: int) -> str:
    """`irl intention` expecting a refusal: its one stderr line (exit 2)."""
    done = apprentice_here(
        "irl", "intention", "--intentions", intentions, "--k", k, "--demos", demos,
        "--run", tmp_path / "nothing",
    )  # fmt: skip
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    return done.stderr


RULE_TERMS = "stop,comfort_over_b_c,overspeed_linear"


def test_intentions_with_their_own_constants_separate_two_styles(two_styles, tmp_path):
    """`--constants intention`: each intention's b_c, d*, cruise share measured from its drivers,
    K = 2 given (3 drivers a style give BIC's penalty little weight; K found is measured by
    bench/multi_intent.py on 10 a style); the aggressive intention brakes harder and stops more, and
    `irl intention` writes its constants into girl.json."""
    out = tmp_path / "intentions.json"
    done = apprentice_here(
        "irl", "cluster", "--demos", two_styles, "--out", out, "--rollouts", "30", "--features",
        RULE_TERMS, "--constants", "intention", "--likelihood", "girl+constants", "--k", "2",
        "--bootstrap", "5", "--workers", "0",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    intentions = json.loads(out.read_text())
    found, truth = memberships(intentions, two_styles)
    assert intentions["criterion"] == "given" and adjusted_rand_index(found, truth) == 1.0
    by_style = {t: intentions["intentions"][f] for f, t in zip(found, truth, strict=True)}
    aggressive, conservative = by_style["aggressive"], by_style["conservative"]
    assert (
        aggressive["reward_config"]["comfortable_decel"]
        > conservative["reward_config"]["comfortable_decel"] + 0.5
    )  # STYLE_PRESETS' decel draws do not overlap
    assert aggressive["weights"]["stop"] > conservative["weights"]["stop"]
    assert "constants: b_c" in done.stdout
    assert "b_c, d*, cruise share" in intention_blocks(out)[0].frame.columns  # the report's section
    run = tmp_path / "aggressive"
    k = intentions["intentions"].index(aggressive)
    made = apprentice_here("irl", "intention", "--intentions", out, "--k", k, "--demos", two_styles,
                           "--run", run)  # fmt: skip
    assert made.returncode == 0, made.stderr
    assert Reward.from_girl(run / "girl.json").config.as_dict() == aggressive["reward_config"]


def test_constant_columns_match_the_whole_recomputation(two_styles):
    """`irl.multi_intent_constants.Gradients` assembles Ĵ_i(c) column by column, each term's column
    kept per value of the constants it reads: the same terms as `terms_under` on every column, and
    under the default constants the same as the terms the units were computed with."""
    from dataclasses import replace

    from irl.driver_gradients import terms_under
    from irl.intent_fit import ClusterSettings, gradients
    from irl.multi_intent_constants import Gradients, IntentUnit, intention_constants
    from irl.reward_config import DEFAULT_REWARD_CONFIG

    features = tuple(RULE_TERMS.split(","))
    settings = ClusterSettings(features, "demos", None, constants="intention")
    units, constants, _ = gradients(two_styles, settings, 0)
    intent_units = [IntentUnit(u, c) for u, c in zip(units, constants, strict=True)]
    cache = Gradients(intent_units, features, np.eye(3))
    measured = intention_constants(intent_units, np.eye(len(units))[0])  # driver 0's own
    for config in (DEFAULT_REWARD_CONFIG, measured, replace(measured, d_star=3.0)):
        terms = cache.of(config)[0]
        for unit, mine in zip(units, terms, strict=True):
            whole = terms_under(unit, features, config)  # equal to rounding (sums in another order)
            np.testing.assert_allclose(mine, whole, rtol=1e-9, atol=1e-12 * np.abs(whole).max())
    default = cache.of(DEFAULT_REWARD_CONFIG)[0][0]
    np.testing.assert_allclose(default, units[0].terms, rtol=1e-9, atol=1e-12 * np.abs(default).max())
    configs = (DEFAULT_REWARD_CONFIG, measured, replace(measured, d_star=3.0))
    distinct = sum(len({getattr(c, name) for c in configs})
                   for name in ("d_star", "comfortable_decel", "cruise_share"))  # fmt: skip
    assert len(cache._columns) == distinct  # one column per term and value of what it reads


def test_refuses_a_likelihood_without_intention_constants(two_styles, tmp_path):
    line = refused(tmp_path, two_styles, "--likelihood", "constants")
    assert "needs constants intention" in line


def test_pooled_girl_term_scores_the_same_jacobians_under_every_intention(two_styles):
    """`girl-pooled+constants`: Σ-GIRL's part of log p_ik is −½ L_i(ω⁰_k; c₀), one table (the pooled
    constants' c₀) whatever each intention's constants, ω⁰_k its responsibility-weighted argmin; the
    rest is the constants' Gaussian. Under `girl+constants` the GIRL part changes with c_k."""
    from irl.intent_fit import ClusterSettings, gradients
    from irl.multi_intent_constants import (
        IntentUnit,
        driver_constants,
        intention_constants,
        log_densities,
        pooled_gradients,
    )

    features = tuple(RULE_TERMS.split(","))
    settings = ClusterSettings(features, "demos", None, constants="intention")
    units, constants, _ = gradients(two_styles, settings, 0)
    intent_units = [IntentUnit(u, c) for u, c in zip(units, constants, strict=True)]
    cache, own = pooled_gradients(intent_units, features), driver_constants(intent_units)
    z = np.eye(2)[np.arange(len(units)) * 2 // len(units)]  # the first half, then the second
    configs = [intention_constants(intent_units, z[:, k]) for k in range(2)]
    assert configs[0] != configs[1]
    index = np.array([np.argmin(z[:, k] @ cache.of(c)[2]) for k, c in enumerate(configs)])
    pooled = cache.of(intention_constants(intent_units, np.ones(len(units))))[2]
    gauss = log_densities(cache, configs, index, own, z, "constants")
    girl = log_densities(cache, configs, index, own, z, "girl-pooled+constants") - gauss
    np.testing.assert_allclose(girl, -0.5 * pooled[:, np.argmin(z.T @ pooled, axis=1)])
    own_constants = log_densities(cache, configs, index, own, z, "girl+constants") - gauss
    assert not np.allclose(own_constants, girl)


def test_rules_fixed_in_every_intention(two_styles, tmp_path):
    """`--rules stop=1,overspeed_linear=2`: every intention's ω keeps overspeed_linear at twice the stop
    weight, GIRL's comfort weight free; the two styles separated and the aggressive intention's stop
    share above the conservative's (it penalises its braking less)."""
    out = tmp_path / "intentions.json"
    done = apprentice_here(
        "irl", "cluster", "--demos", two_styles, "--out", out, "--rollouts", "30", "--features",
        RULE_TERMS, "--constants", "intention", "--likelihood", "girl-pooled+constants", "--rules",
        "stop=1,overspeed_linear=2", "--k", "2", "--bootstrap", "5", "--workers", "0",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    intentions = json.loads(out.read_text())
    found, truth = memberships(intentions, two_styles)
    assert adjusted_rand_index(found, truth) == 1.0
    assert intentions["settings"]["rules"] == {"stop": 1.0, "overspeed_linear": 2.0}
    assert (
        "likelihood girl-pooled+constants; rules at fixed weights: stop 1, overspeed_linear 2"
        in done.stdout
    )
    for intention in intentions["intentions"]:
        weights = intention["weights"]
        assert weights["overspeed_linear"] == pytest.approx(2.0 * weights["stop"])
        assert weights["comfort_over_b_c"] > 0.0
    by_style = {t: intentions["intentions"][f] for f, t in zip(found, truth, strict=True)}
    assert by_style["aggressive"]["weights"]["stop"] > by_style["conservative"]["weights"]["stop"]


@pytest.mark.parametrize(
    ("extra", "expected"),
    [
        (("--rules", "stop=1"), "rules in the clustering need constants intention"),
        (("--constants", "intention", "--rules", "speed=1"), "rule 'speed' is not a term"),
        (("--constants", "intention", "--rules", "stop=-1"), "must be a positive number"),
    ],
)
def test_refuses_bad_rules(two_styles, tmp_path, extra, expected):
    assert expected in refused(tmp_path, two_styles, "--features", RULE_TERMS, *extra)
