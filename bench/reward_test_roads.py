"""The test of a recovered reward per style, on roads: is the optimum of each style's ω closest to its
own style's driving, and how far from it?

For each style (normal, aggressive, conservative) and seed: 150 SUMO demonstrations of that style (30
bad, 25–70 km/h; `--episodes`: another number, a fifth bad) on the 12 training roads of
configs/family.toml → the MLP θ_E on the good ones →
GIRL (demos, the simplex or a split) on a feature set → the exact optimum (`agent.planner.plan`, γ
0.995) of the recovered ω on the unseen roads of `bench/reward_terms.py` (6 roads of
configs/families/unseen.toml, seed 2; 25 fair starts of 30–90 km/h). SUMO's driver of each style
(`style_preset`) drives the same cases. Per style metric (`sumo_net.metrics.STYLE_METRICS`), the median
over the cases; a style's neighbour distance on a metric is the smallest |median| difference between
its drivers and another style's. The target (issue 24): the optimum closest to its own style (the
distance over the metrics in units of the pooled within-style spread, the standard deviation of the
per-case values about each style's median, pooled), and its gap to its own style ≤ ⅓ of the
neighbour distance on every metric. Each row is reported twice: `medians`, the differences of the
medians over the cases, and `paired`, the median over the cases of the per-case differences (each
style's drivers of a case at their median), which does not mix roads of different lengths; the
target is read on `drawn`, paired.

    python bench/reward_test_roads.py [--seeds 0] [--workers 1] [--features stop,comfort,...]
        [--rules stop=1,overspeed_linear=10] [--constants fixed|demos] [--d-step 1.0]
        [--references preset middle drawn] [--drawn-per-case 20]

`--constants demos` measures each style's b_c, d* and cruise share from its own good demonstrations
(`irl.demo_constants`); `fixed` (the default) gives every style the normal driver's. `--d-step` is the
planner's grid spacing in d_stop (m, `agent.planner.PlannerGrid`, default 1 m). `--references` names
the style drivers the optimum is compared with (`style_drives`, default all three): `preset`, the
style's SUMO preset, `middle`, every drawn attribute at the middle of its draw, the centre of the
drivers the style's demonstrations draw (the preset's stop gap is not, for the aggressive and
conservative styles: bench/approach_profile.md), and `drawn`, `--drawn-per-case` drivers per case
(default `DRAWN_PER_CASE`) drawn as the demonstrations draw theirs
(`irl.demos.sumo_drivers.draw_driver`, from a stream of their own): the style's population, on which
the target is read (the demonstrations are that population; a preset is one driver of it).

Writes bench/reward_test_roads.csv and a section on top of bench/reward_test_roads.md (the earlier
sections kept below it).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.expert_family import TRAIN_FAMILY  # noqa: E402
from bench.reward_terms import optimum_drives, unseen_cases  # noqa: E402

HERE = Path(__file__).resolve().parent
STYLES = ("conservative", "normal", "aggressive")
"""The styles, in order of their speed."""
REFERENCES = ("preset", "middle", "drawn")
"""The style's drivers the optimum is compared with: its preset, its draws' middle, or drivers drawn as
its demonstrations draw them (`style_drives`)."""
DRAWN_PER_CASE = 20
"""The `drawn` reference's drivers per case (each its own draw of the style's `draw.` ranges): 500 per
style on the 25 unseen cases, so that the medians' sampling error (about range / (2 √n) for a uniform
draw: 0.03 m of the conservative stop gap's 1.5 m) stays below ⅓ of the styles' distances. The paired
reading's, each case's median of 20, is larger: 0.05–0.06 m (sd of the paired rest over 4 populations,
bench/d_star_rests.py), the size of d*'s (the demonstrations' mean rest, `irl.demo_constants`)."""
DEMOS = 150
"""Demonstrations per style and seed (the paper's 150, a fifth of them bad; `--episodes`)."""
TITLE = "# The test of a recovered reward per style, on roads"
"""bench/reward_test_roads.md's first line; each run's section goes below it, above the earlier ones."""
SHARE = 1.0 / 3.0
"""The largest gap to its own style, as a share of the neighbour distance (issue 24)."""


def parse_rules(text: str) -> dict[str, float]:
    """`--rules` "term=weight,..." as {term: weight} (`apprentice irl fit --rules`'s parser; empty: the
    simplex)."""
    from apprentice.cli.irl import rule_weights

    return rule_weights(text) if text else {}


def draw_middle(scenario, style: str) -> dict[str, str]:
    """Each of the style's `draw.` ranges at its middle: attribute → value (the centre of the drivers
    its demonstrations draw; the preset is that centre for every attribute but the normal style's
    only, sumo_net/build.py STYLE_PRESETS: bench/approach_profile.md)."""
    from irl.demos.sumo_drivers import draw_ranges

    return {name: f"{0.5 * (lo + hi):.4f}" for name, (lo, hi) in draw_ranges(scenario, style).items()}


def style_drivers(
    scenario, style: str, reference: str, rng: np.random.Generator, drawn: int = DRAWN_PER_CASE
) -> list[dict]:
    """The vType attributes of `style`'s drivers of one case (each road's car): `preset`, the style's
    preset; `middle`, every drawn attribute at the middle of its draw (`draw_middle`); `drawn`,
    `drawn` drivers drawn from `rng` as the demonstrations draw theirs (`draw_driver`)."""
    from apprentice.evaluation.resolve import reference_driver, style_preset
    from irl.demos.sumo_drivers import draw_driver

    if reference == "drawn":
        return [draw_driver(scenario, style, rng) for _ in range(drawn)]
    preset = style_preset(scenario, style)
    if reference == "middle":
        preset = {**preset, **draw_middle(scenario, style)}
    return [reference_driver(scenario, preset)]


def style_drives(
    cases: list, style: str, reference: str = "preset", population: int = 0, drawn: int = DRAWN_PER_CASE
) -> list:
    """SUMO's drivers of `style` (`style_drivers`, `drawn` per case) on each case, case by case. The
    `drawn` drivers come from the stream `REFERENCE_STREAM` of seed `population` (0: the bench's, one
    population for every seed of the bench; another: a fresh population, to measure the reading's own
    sampling error, bench/d_star_rests.py), none of them a demonstrator (the demonstrations draw from
    their seed's own stream)."""
    from irl.demos.sumo_drivers import REFERENCE_STREAM, ExpertEpisode, run_expert_episode
    from sumo_net import StopSignEnv
    from sumo_net.scenario import Scenario

    rng = np.random.default_rng([population, REFERENCE_STREAM, STYLES.index(style)])
    env, trajectories = StopSignEnv(), []
    try:
        for case in cases:
            for driver in style_drivers(Scenario.load(case.scenario), style, reference, rng, drawn):
                trajectories.append(run_expert_episode(env, ExpertEpisode(case, style, driver)))
    finally:
        env.close()
    return trajectories


def style_demos(style: str, seed: int, work: Path, episodes: int = DEMOS):
    """`style`'s `episodes` SUMO demonstrations (a fifth bad, 25–70 km/h) on the training roads, made
    once in `work` (demos_<style>_<seed>.csv; demos_<style>_<seed>_<episodes>.csv if not 150) and
    loaded."""
    from apprentice.config import scenario_folders
    from irl.demos.dataset import DemoSet
    from irl.demos.generate import DemoSpec, generate_demos

    path = work / (
        f"demos_{style}_{seed}.csv" if episodes == DEMOS else f"demos_{style}_{seed}_{episodes}.csv"
    )
    if not path.is_file():
        roads = [str(f) for f in scenario_folders(TRAIN_FAMILY, workers=1)]
        spec = DemoSpec(style, episodes, episodes // 5, (25.0, 70.0), seed, roads)
        generate_demos(spec, 1, path, ["bench/reward_test_roads.py"])
    return DemoSet.load(path)


def style_reward(style: str, seed: int, settings, work: Path, pool, episodes: int = DEMOS) -> tuple:
    """GIRL's reward from `style`'s demonstrations on the training roads (its constants by
    `settings.constants`, `irl.demo_constants`), and its scale-free residual."""
    from irl.demo_constants import demo_constants
    from irl.expert_fit import fit_expert
    from irl.girl_inputs import GIRL_GAMMA, girl_inputs
    from irl.policy_io import ExpertClass
    from irl.reward import Reward
    from irl.reward_fit import fit_girl

    demos = style_demos(style, seed, work, episodes)
    expert = fit_expert(demos, "good", policy_class=ExpertClass("mlp")).policy
    config = demo_constants(demos, settings.constants)
    inputs = girl_inputs(demos, expert, settings.features, "demos", config, pool=pool, seed=seed)
    result = fit_girl(inputs, GIRL_GAMMA, 0, 0, settings.rule_columns())
    return Reward(result.weights, settings.features, config), result.scale_free_residual


def per_case(trajectories: list) -> pd.DataFrame:
    """(cases, metrics) each case's style metrics."""
    from sumo_net.metrics import style_values

    return pd.DataFrame([style_values(t) for t in trajectories])


def case_medians(frame: pd.DataFrame, n_cases: int) -> pd.DataFrame:
    """(n_cases, metrics) each case's drivers at their median, from `frame` (C·n, metrics), n drivers
    per case, case by case (the paired reading's reference)."""
    return frame.groupby(np.arange(len(frame)) // (len(frame) // n_cases)).median()


def style_rows(optimum: dict, drivers: dict, seed: int, reference: str, paired: bool) -> list[dict]:
    """Per style: the optimum's medians, its gaps to its own style's drivers (`reference`) and its
    neighbour distances, the closest style and whether both targets hold. `paired`: each gap and
    distance the median over the cases of the per-case difference (each style's drivers of a case
    at their median), not the difference of the medians over the cases (`drivers[s]` (C·n, metrics),
    n drivers per case, case by case)."""
    n_cases = len(next(iter(optimum.values()))["optimum"])
    spread = np.sqrt(pd.concat([(f - f.median()) ** 2 for f in drivers.values()]).mean())

    def apart(x: pd.DataFrame, y: pd.DataFrame) -> pd.Series:  # signed, per metric
        return (x - y).median() if paired else x.median() - y.median()

    ref, rows = drivers, []
    if paired:  # each case's drivers at their median
        ref = {s: case_medians(f, n_cases) for s, f in drivers.items()}
    for style, frame in optimum.items():
        mine = frame["optimum"].reset_index(drop=True)
        distance = {o: float(np.linalg.norm(apart(mine, ref[o]) / spread)) for o in STYLES}
        others = [apart(ref[style], ref[o]).abs() for o in STYLES if o != style]
        share = apart(mine, ref[style]).abs() / pd.concat(others, axis=1).min(axis=1)
        rows.append({
            "reference": reference, "statistic": "paired" if paired else "medians", "seed": seed,
            "style": style, "weights": frame["weights"], "residual": frame["residual"],
            **frame["constants"], **{f"optimum_{k}": v for k, v in mine.median().items()},
            **{f"own_{k}": v for k, v in drivers[style].median().items()},
            **{f"gap_share_{k}": v for k, v in share.items()},
            "closest": min(distance, key=distance.get),
            "closest_holds": min(distance, key=distance.get) == style,
            "gaps_hold": bool((share <= SHARE).all()),
        })  # fmt: skip
    return rows


def run_seed(
    seed: int, settings, cases: list, work: Path, pool, grid, references: dict, args
) -> list[dict]:
    """One seed: each style's reward from its `args.episodes` demonstrations,
    its optimum (planned on `grid`) on the cases, against every style's drivers of each reference
    (`references`: name → style → (C·n, metrics) `per_case`)."""
    optimum = {}
    for style in STYLES:
        reward, residual = style_reward(style, seed, settings, work, pool, args.episodes)
        frame = per_case(optimum_drives(reward, cases, pool, grid))
        weights = " · ".join(f"{t} {w:.3f}" for t, w in zip(reward.terms, reward.weights, strict=True))
        c = reward.config
        constants = {
            "b_c_ms2": c.comfortable_decel,
            "d_star_m": c.d_star,
            "cruise_share": c.cruise_share,
        }
        optimum[style] = {
            "optimum": frame, "weights": weights, "residual": residual, "constants": constants
        }  # fmt: skip
        print(style, weights, frame.median().round(3).to_dict(), flush=True)
    rows = []
    for reference, drivers in references.items():
        rows += [
            r for paired in (False, True) for r in style_rows(optimum, drivers, seed, reference, paired)
        ]
    return rows


def write_report(rows: list[dict], command: str, cases: list, args, earlier: str, stop_s: tuple) -> None:
    """bench/reward_test_roads.csv (this run's rows) and bench/reward_test_roads.md: this run's section
    on top of the `earlier` ones (`earlier_sections`); `stop_s` (min, max) the cases' times to stop."""
    from apprentice.report.blocks import markdown_table

    table = pd.DataFrame(rows)
    table.to_csv(HERE / "reward_test_roads.csv", index=False)
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                            cwd=ROOT).stdout.strip()  # fmt: skip
    lines = [
        TITLE,
        "",
        f"## A run of {time.strftime('%Y-%m-%d')}, commit {commit}",
        "",
        f"`{command}` (2 cores shared with other work). Each style's GIRL ω from its own "
        f"{args.episodes} SUMO demonstrations on the 12 training roads; its exact optimum and every "
        f"style's SUMO driver on {len(cases)} unseen cases ({args.roads} roads of "
        "configs/families/unseen.toml, seed 2, fair starts of 30–90 km/h). "
        "Medians over the cases. b_c_ms2, d_star_m, cruise_share: the reward's constants (--constants "
        "demos: over the style's good stopped demonstrations, b_c and the cruise share their medians, "
        "d* their rests' mean, irl.demo_constants). "
        "gap_share: |optimum − own style| / the nearest other style's distance, per metric (target "
        "≤ 0.33 on every metric); closest: the style whose medians are nearest in pooled "
        "within-style spreads (target: its own).",
        "",
        "Against `reference`: preset, the style's SUMO preset; middle, its drawn attributes at the "
        "middle of their draws (the centre of the drivers its demonstrations draw); drawn, "
        f"{args.drawn_per_case} drivers per case drawn as its demonstrations draw theirs (medians and "
        "spreads over drivers × cases). The target is read on `drawn`: a style's demonstrations are "
        "drawn drivers, one draw per episode, so its own style on the unseen cases is that population, "
        "not one driver of it.",
        "",
        "`statistic`: medians, the gaps and distances between the medians over the cases; paired, the "
        "median over the cases of the per-case difference (each style's drivers of a case at their "
        "median), so that roads of different lengths are not mixed (the cases' times to stop run from "
        f"{stop_s[0]:.0f} to {stop_s[1]:.0f} s, each case's drivers at their median). The target is "
        "read on `drawn`, paired.",
        "",
    ]
    for (reference, statistic), part in table.groupby(["reference", "statistic"], sort=False):
        lines += [
            markdown_table(part, digits=3),
            "",
            f"{reference}, {statistic}: " + count_line(part),
            "",
        ]
    (HERE / "reward_test_roads.md").write_text("\n".join(lines) + earlier)
    print("\n".join(lines))


def earlier_sections(path: Path) -> str:
    """The report's sections below its title (earlier runs and their discussion, kept under the new
    run's); empty without a report."""
    text = path.read_text() if path.is_file() else ""
    return text.removeprefix(TITLE + "\n")


def stop_times(references: dict, n_cases: int) -> tuple[float, float]:
    """(min, max) s of the cases' times to stop over every reference and style, each case's drivers
    at their median (`case_medians`)."""
    times = pd.concat([case_medians(frame, n_cases)["time_to_stop_s"]
                       for drivers in references.values() for frame in drivers.values()])  # fmt: skip
    return float(times.min()), float(times.max())


def count_line(table: pd.DataFrame) -> str:
    """The rows that meet each target, and each metric's."""
    from sumo_net.metrics import STYLE_METRICS

    n = len(table)
    per_metric = ", ".join(
        f"{name} {int((table[f'gap_share_{name}'] <= SHARE).sum())}/{n}" for name in STYLE_METRICS
    )
    return (
        f"Closest to its own style: {int(table['closest_holds'].sum())}/{n}; every gap ≤ ⅓ of the "
        f"neighbour distance: {int(table['gaps_hold'].sum())}/{n}; per metric: {per_metric}."
    )


def main() -> None:
    from agent.planner import PlannerGrid
    from irl.demo_constants import CONSTANTS
    from irl.reward_fit import GirlSettings
    from sumo_net.rollout import RolloutPool

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--roads", type=int, default=6)
    parser.add_argument("--features", default="stop,comfort,overspeed_linear,anticipation_linear")
    parser.add_argument("--rules", default="", help="term=weight,... (the split); empty: simplex")
    parser.add_argument("--constants", choices=CONSTANTS, default="fixed")
    parser.add_argument("--d-step", type=float, default=PlannerGrid().d_step, help="planner grid (m)")
    parser.add_argument("--references", nargs="+", choices=REFERENCES, default=list(REFERENCES))
    parser.add_argument("--work", type=Path, default=Path("/tmp/reward_test_roads"))
    parser.add_argument("--episodes", type=int, default=DEMOS, help="demonstrations per style")
    parser.add_argument(
        "--drawn-per-case", type=int, default=DRAWN_PER_CASE, help="`drawn` drivers per case"
    )
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    settings = GirlSettings(args.features.split(","), "demos", rules=parse_rules(args.rules),
                            constants=args.constants)  # fmt: skip
    cases = unseen_cases(args.roads, args.workers)
    command = " ".join(["python bench/reward_test_roads.py", *sys.argv[1:]])
    earlier = earlier_sections(HERE / "reward_test_roads.md")
    rows = []
    with RolloutPool(args.workers) as pool:
        references = {  # the drivers draw nothing from the bench's seed: driven once
            ref: {
                style: per_case(style_drives(cases, style, ref, drawn=args.drawn_per_case))
                for style in STYLES
            }
            for ref in args.references
        }
        stop_s = stop_times(references, len(cases))
        for seed in args.seeds:
            grid = PlannerGrid(d_step=args.d_step)
            rows += run_seed(seed, settings, cases, args.work, pool, grid, references, args)
            write_report(rows, command, cases, args, earlier, stop_s)


if __name__ == "__main__":
    main()
