"""The evaluation report: one self-contained HTML file and its Markdown twin, from an evaluation folder.

The report is a list of blocks (headings, paragraphs, tables, figures) rendered twice: to HTML with the
figures embedded as base64 PNG data URIs, and to Markdown with the PNG files beside it in `figures/`.
It holds the summary table split by family (seen / unseen), per policy the paper's Fig. 4/5 ("distance
vs velocity" and "distance vs acceleration": the band of states visited over the batch, the SUMO
reference from 60 km/h on the training road, the limit and the ±0.5 g critical lines), the training
curves (Fig. 3), GIRL's weights, the style comparison with the demonstrations, and the worst cases with
the command that replays each. Every file is written atomically, the HTML last.
"""

from __future__ import annotations

import base64
import html
import json
import re
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from apprentice.evaluation.batch import KMH
from apprentice.evaluation.results import family_order, load_metrics, load_trajectories, stop_error
from apprentice.evaluation.runner import DEMOS_NAME, REFERENCE_CASE
from apprentice.pipeline import DDPG_POLICY, REINFORCE_POLICY, Run
from sumo_net.env import STATE_FIELDS
from sumo_net.errors import InputError
from sumo_net.files import atomic_write, save_figure
from sumo_net.metrics import HALF_G, STYLE_METRICS
from sumo_net.trajectory import Trajectory

BIN_WIDTH = 5.0
"""Width (m) of the distance bins over which the band of visited states is taken."""
BAND_PERCENTILES = (10.0, 90.0)
"""The inner band; the outer one is min–max."""
WORST_CASES = 3
"""Worst cases listed per policy."""
STYLE_TOLERANCE = {
    "cruise_ratio": 0.01,
    "peak_braking_ms2": 0.1,
    "stop_distance_m": 0.5,
    "time_to_stop_s": 1.0,
}
"""Smallest spread that counts for each style metric (units of the metric): a learned driver is "like
the demonstrator" on a metric when its mean lies within one standard deviation of the demonstrations'
mean, and a spread this small would call a trivial difference a different style."""

COLOURS = {"band": "tab:blue", "reference": "darkgreen", "limit": "black", "critical": "tab:red"}
TRAINING_CURVES = {"reinforce": "reinforce/fig3_reinforce.png", "ddpg": "ddpg/fig3_ddpg.png"}
ARTIFACTS = {"expert": "expert_policy.npz", "reinforce": REINFORCE_POLICY, "ddpg": DDPG_POLICY}


# -- blocks and their two renderings ----------------------------------------------------------------


@dataclass(frozen=True)
class Heading:
    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    """Text with `code` spans."""

    text: str


@dataclass(frozen=True)
class Code:
    text: str


@dataclass(frozen=True)
class Table:
    """A table of already formatted cells."""

    frame: pd.DataFrame


@dataclass(frozen=True)
class Figure:
    path: Path
    caption: str
    """What it shows (both renderings print it under the figure)."""
    alt: str
    """A short description for the image's alt text."""


Block = Heading | Paragraph | Code | Table | Figure


def _inline_html(text: str) -> str:
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))


def render_html(title: str, blocks: Sequence[Block]) -> str:
    """One self-contained page: figures as data URIs, no outside resources."""
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{html.escape(title)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
        "table{border-collapse:collapse;margin:1em 0;font-size:0.85em}"
        "th,td{border:1px solid #bbb;padding:0.25em 0.5em;text-align:right}"
        "th{background:#eee}td:first-child,th:first-child{text-align:left}"
        "pre{background:#f4f4f4;padding:0.6em;overflow-x:auto}figure{margin:1em 0}"
        "img{max-width:100%}figcaption{font-size:0.9em;color:#333}</style>",
        "</head><body>",
        f"<h1>{html.escape(title)}</h1>",
    ]
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"<h{block.level}>{html.escape(block.text)}</h{block.level}>")
        elif isinstance(block, Paragraph):
            parts.append(f"<p>{_inline_html(block.text)}</p>")
        elif isinstance(block, Code):
            parts.append(f"<pre><code>{html.escape(block.text)}</code></pre>")
        elif isinstance(block, Table):
            parts.append(block.frame.to_html(index=False, escape=True, border=0))
        else:
            data = base64.b64encode(block.path.read_bytes()).decode("ascii")
            parts.append(
                f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(block.alt)}">'
                f"<figcaption>{_inline_html(block.caption)}</figcaption></figure>"
            )
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _markdown_table(frame: pd.DataFrame) -> str:
    def cell(value: Any) -> str:
        return str(value).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(cell(c) for c in frame.columns) + " |"]
    lines.append("|" + "|".join("---" for _ in frame.columns) + "|")
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join(lines)


def render_markdown(title: str, blocks: Sequence[Block], folder: Path) -> str:
    """The Markdown twin: figures linked relative to `folder`, where the .md lives."""
    parts = [f"# {title}"]
    for block in blocks:
        if isinstance(block, Heading):
            parts.append(f"{'#' * block.level} {block.text}")
        elif isinstance(block, Paragraph):
            parts.append(block.text)
        elif isinstance(block, Code):
            parts.append(f"```sh\n{block.text}\n```")
        elif isinstance(block, Table):
            parts.append(_markdown_table(block.frame))
        else:
            parts.append(
                f"![{block.alt}]({block.path.relative_to(folder).as_posix()})\n\n*{block.caption}*"
            )
    return "\n\n".join(parts) + "\n"


# -- formatting -------------------------------------------------------------------------------------


def _number(digits: int, scale: float = 1.0) -> Callable[[Any], str]:
    def format_(value: Any) -> str:
        if value is None or (isinstance(value, float) and not np.isfinite(value)):
            return "–" if value is None or np.isnan(value) else ("∞" if value > 0 else "−∞")
        return f"{float(value) * scale:.{digits}f}"

    return format_


def _formatted(
    frame: pd.DataFrame, columns: dict[str, tuple[str, Callable[[Any], str]]]
) -> pd.DataFrame:
    """The chosen columns, renamed to their labels and formatted to strings."""
    return pd.DataFrame({label: frame[name].map(fmt) for name, (label, fmt) in columns.items()})


TEXT = str
PERCENT = _number(0, 100.0)

SUMMARY_COLUMNS = {
    "policy": ("policy", TEXT),
    "family": ("family", TEXT),
    "cases": ("cases", TEXT),
    "success_rate": ("success %", PERCENT),
    "stopped_in_window_rate": ("stop window %", PERCENT),
    "speed_ok_rate": ("speed ok %", PERCENT),
    "comfort_ok_rate": ("comfort ok %", PERCENT),
    "ran_stop": ("ran stop", TEXT),
    "stop_distance_mean_m": ("stop mean (m)", _number(2)),
    "stop_distance_worst_m": ("stop worst (m)", _number(2)),
    "time_to_stop_mean_s": ("time to stop (s)", _number(1)),
    "settle_time_max_s": ("settle max (s)", _number(1)),
    "peak_overspeed_max": ("overspeed max %", _number(1, 100.0)),
    "peak_abs_a_max_ms2": ("peak |a| max (m/s²)", _number(2)),
    "peak_jerk_max_ms3": ("peak jerk max (m/s³)", _number(1)),
    "time_over_half_g_max_s": ("> 0.5 g max (s)", _number(1)),
    "return_mean": ("return mean", _number(2)),
    "return_min": ("return min", _number(2)),
    "errors": ("errors", TEXT),
}


# -- figures ----------------------------------------------------------------------------------------


def band(episodes: Sequence[np.ndarray], field: str, scale: float = 1.0) -> pd.DataFrame:
    """The band of `field` (× scale) over episodes' states, per `BIN_WIDTH` m of distance to the line.

    episodes: each (T + 1, len(STATE_FIELDS)). Returns one row per occupied bin: `d` (bin centre, m),
    `low`, `p_low`, `median`, `p_high`, `high`.
    """
    states = np.concatenate(episodes)
    d = states[:, STATE_FIELDS.index("d_stop")]
    y = states[:, STATE_FIELDS.index(field)] * scale
    keep = d >= 0.0
    frame = pd.DataFrame({"bin": np.floor(d[keep] / BIN_WIDTH), "y": y[keep]})
    groups = frame.groupby("bin")["y"]
    low, high = BAND_PERCENTILES
    result = pd.DataFrame(
        {
            "low": groups.min(),
            "p_low": groups.quantile(low / 100.0),
            "median": groups.median(),
            "p_high": groups.quantile(high / 100.0),
            "high": groups.max(),
        }
    ).reset_index()
    result["d"] = (result["bin"] + 0.5) * BIN_WIDTH
    return result


def _column(states: np.ndarray, name: str) -> np.ndarray:
    return states[:, STATE_FIELDS.index(name)]


def _draw_band(ax, episodes: Sequence[np.ndarray], field: str, scale: float) -> None:
    values = band(episodes, field, scale)
    low, high = BAND_PERCENTILES
    ax.fill_between(values["d"], values["low"], values["high"], color=COLOURS["band"], alpha=0.2,
                    lw=0, label="states visited: min–max")  # fmt: skip
    ax.fill_between(values["d"], values["p_low"], values["p_high"], color=COLOURS["band"], alpha=0.4,
                    lw=0, label=f"states visited: {low:g}–{high:g} %")  # fmt: skip
    ax.plot(values["d"], values["median"], color=COLOURS["band"], lw=1.0, label="states visited: median")


def _save(fig, out: Path) -> Path:
    """Write a figure atomically and close it."""
    return save_figure(fig, out)


def policy_figure(
    policy: str,
    families: dict[str, list[np.ndarray]],
    references: dict[str, list[np.ndarray]],
    titles: dict[str, str],
    out: Path,
) -> Path:
    """The paper's Fig. 4/5 for one policy: a column per family, speed above and acceleration below.

    families: family → its episodes' states; references: family → the reference episodes drawn over it.
    """
    columns = list(families)
    fig, axes = plt.subplots(
        2, len(columns), figsize=(6.2 * len(columns), 8.2), squeeze=False, layout="constrained"
    )
    for j, family in enumerate(columns):
        ax_v, ax_a = axes[0, j], axes[1, j]
        episodes = families[family]
        _draw_band(ax_v, episodes, "v", 1.0 / KMH)
        _draw_band(ax_a, episodes, "a", 1.0)
        shown: set[tuple[float, ...]] = set()
        for states in episodes:  # one limit line per distinct profile of the family's roads
            profile = tuple(np.round(_column(states, "v_lim") / KMH, 1)[:: max(1, len(states) // 50)])
            key = (round(float(_column(states, "d_stop")[0])), *profile)
            if key in shown:
                continue
            ax_v.plot(
                _column(states, "d_stop"),
                _column(states, "v_lim") / KMH,
                color=COLOURS["limit"],
                lw=1.2,
                drawstyle="steps-post",
                label=None if shown else "speed limit",
            )
            shown.add(key)
        for i, states in enumerate(references.get(family, [])):
            name = "SUMO driver from 60 km/h (reference)" if i == 0 else None
            d = _column(states, "d_stop")
            ax_v.plot(d, _column(states, "v") / KMH, color=COLOURS["reference"], lw=1.6, label=name)
            ax_a.plot(d, _column(states, "a"), color=COLOURS["reference"], lw=1.6, label=name)
        for sign in (1, -1):
            ax_a.axhline(sign * HALF_G, color=COLOURS["critical"], ls="--", lw=1.2,
                         label="±0.5 g (critical value)" if sign > 0 else None)  # fmt: skip
        ax_v.set(ylabel="speed (km/h)", title=f"(a) distance vs velocity — {titles[family]}")
        ax_a.set(ylabel="acceleration (m/s²)", title=f"(b) distance vs acceleration — {titles[family]}")
        for ax in (ax_v, ax_a):
            ax.set_xlabel("distance to the stop line (m)")
            ax.set_xlim(left=max(float(_column(s, "d_stop")[0]) for s in episodes) + 10.0, right=-5.0)
            ax.grid(alpha=0.3)
        ax_v.set_ylim(bottom=0.0)
    legend: dict[str, Any] = {}
    for ax in axes.flat:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, handle)
    fig.legend(legend.values(), legend.keys(), loc="outside lower center", ncol=4, fontsize=8)
    fig.suptitle(f"{policy}: states visited over the batch (the paper's Fig. 4/5)")
    return _save(fig, out)


def girl_figure(girl: dict[str, Any], out: Path) -> Path:
    """GIRL's weights with their bootstrap intervals, the paper's ω beside them, and the column norms."""
    names = list(girl["weights"])
    weights = np.array([girl["weights"][n] for n in names])
    x = np.arange(len(names))
    fig, (ax_w, ax_n) = plt.subplots(1, 2, figsize=(10, 3.8))
    if girl.get("intervals"):
        intervals = np.array(girl["intervals"], dtype=float)
        errors = np.abs(np.vstack([weights - intervals[:, 0], intervals[:, 1] - weights]))
    else:
        errors = None
    ax_w.bar(x - 0.18, weights, 0.36, yerr=errors, capsize=4, color="tab:blue",
             label=f"GIRL ω ({girl.get('feature_set', '?')} features), 5–95 % interval")  # fmt: skip
    if girl.get("paper_weights"):
        ax_w.bar(x + 0.18, girl["paper_weights"], 0.36, color="tab:gray", alpha=0.6,
                 label="the paper's ω (paper features)")  # fmt: skip
    ax_w.set(xticks=x, xticklabels=names, ylabel="weight ω (simplex)", title="recovered reward weights")
    ax_w.set_ylim(0.0, 1.05)
    ax_w.legend(loc="upper left", fontsize=8)
    norms = np.array(girl["column_norms"], dtype=float)
    ax_n.bar(x, np.maximum(norms, 1e-12), color="tab:orange", label="‖J column‖ (relative)")
    ax_n.set(xticks=x, xticklabels=names, ylabel="relative norm", yscale="log",
             title="Jacobian column norms (0 = not identifiable)")  # fmt: skip
    ax_n.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return _save(fig, out)


def replay_figure(trajectory: Trajectory, out: str | Path, title: str) -> Path:
    """One episode's speed and acceleration over the distance to the stop line, limit and ±0.5 g."""
    d = trajectory["d_stop"]
    fig, (ax_v, ax_a) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    ax_v.plot(d, trajectory["v"] / KMH, color=COLOURS["band"], label="speed")
    ax_v.plot(d, trajectory["v_lim"] / KMH, color=COLOURS["limit"], drawstyle="steps-post",
              label="speed limit")  # fmt: skip
    ax_a.plot(d, trajectory["a"], color=COLOURS["band"], label="acceleration")
    for sign in (1, -1):
        ax_a.axhline(
            sign * HALF_G, color=COLOURS["critical"], ls="--", label="±0.5 g" if sign > 0 else None
        )
    ax_v.set(ylabel="speed (km/h)", title=f"{title}: {trajectory.outcome} at {trajectory.d_final:.2f} m")
    ax_v.set_ylim(bottom=0.0)
    ax_a.set(ylabel="acceleration (m/s²)", xlabel="distance to the stop line (m)")
    ax_a.invert_xaxis()
    for ax in (ax_v, ax_a):
        ax.grid(alpha=0.3)
        ax.legend(loc="lower left")
    fig.tight_layout()
    return _save(fig, Path(out))


# -- the report -------------------------------------------------------------------------------------


def _read_evaluation(folder: Path) -> dict[str, Any]:
    path = folder / "evaluation.json"
    try:
        info = json.loads(path.read_text())
        return {**info, "metrics": load_metrics(folder / "metrics.csv")}
    except FileNotFoundError as error:
        raise InputError(
            f"{folder}: not a complete evaluation ({Path(error.filename).name} is absent)"
        ) from None
    except (json.JSONDecodeError, KeyError, ValueError) as error:
        raise InputError(f"{folder}: unreadable evaluation ({error})") from None


def _family_title(metrics: pd.DataFrame, family: str) -> str:
    rows = metrics[metrics["family"] == family]
    return f"{family} ({len(rows)} cases, {100 * rows['success'].mean():.0f} % success)"


def _policy_figures(evaluation: Path, metrics: pd.DataFrame, figures: Path) -> list[Block]:
    """Fig. 4/5 per evaluated policy, with a caption that says what it shows in numbers."""
    blocks: list[Block] = []
    trajectories = evaluation / "trajectories"
    reference = load_trajectories(trajectories / "reference.npz").get(REFERENCE_CASE)
    sumo = metrics[metrics["policy"] == "sumo"]
    sumo_states = load_trajectories(trajectories / "sumo.npz") if not sumo.empty else {}
    families = family_order(metrics["family"])
    for policy in dict.fromkeys(metrics["policy"]):
        mine = metrics[metrics["policy"] == policy]
        states = load_trajectories(trajectories / f"{policy}.npz")
        by_family = {
            family: [states[c] for c in mine.loc[mine["family"] == family, "case_id"] if c in states]
            for family in families
        }
        by_family = {family: episodes for family, episodes in by_family.items() if episodes}
        if not by_family:
            blocks.append(Paragraph(f"`{policy}`: no episode ran (every case failed), so no figure."))
            continue
        references: dict[str, list[np.ndarray]] = {}
        for family in by_family:
            if family == "seen" and reference is not None:
                references[family] = [reference]
            else:
                at_60 = sumo[(sumo["family"] == family) & (sumo["initial_speed_kmh"].round(6) == 60.0)]
                references[family] = [sumo_states[c] for c in at_60["case_id"] if c in sumo_states]
        titles = {family: _family_title(mine, family) for family in by_family}
        path = policy_figure(policy, by_family, references, titles, figures / f"fig45_{policy}.png")
        blocks.append(Figure(path, _policy_caption(policy, mine, by_family), f"Fig. 4/5 of {policy}"))
    return blocks


def _policy_caption(policy: str, metrics: pd.DataFrame, families: dict[str, list[np.ndarray]]) -> str:
    parts = []
    for family in families:
        rows = metrics[(metrics["family"] == family) & (metrics["error"] == "")]
        parts.append(
            f"{family}: {100 * rows['success'].mean():.0f} % success, ends "
            f"{rows['stop_distance_m'].median():.1f} m before the line (median; "
            f"{rows['stop_distance_m'].min():.1f}–{rows['stop_distance_m'].max():.1f} m), peak |a| "
            f"≤ {rows['peak_abs_a_ms2'].max():.2f} m/s², overspeed after settling ≤ "
            f"{100 * rows['peak_overspeed'].max():.1f} %"
        )
    low, high = BAND_PERCENTILES
    return (
        f"`{policy}`: shaded, the states visited over the batch (min–max and {low:g}–{high:g} % per "
        f"{BIN_WIDTH:g} m of distance); dark green, SUMO's driver from 60 km/h (on the 400 m training "
        "road for the seen family); black, the limit; red, ±0.5 g. " + "; ".join(parts) + "."
    )


def _summary_blocks(evaluation: Path) -> list[Block]:
    summary = pd.read_csv(evaluation / "summary.csv", dtype={"policy": str, "family": str})
    gamma = json.loads((evaluation / "evaluation.json").read_text())["gamma"]
    blocks: list[Block] = [Table(_formatted(summary, SUMMARY_COLUMNS))]
    blocks.append(
        Paragraph(
            "Success (`sumo_net.success`): at rest 0–5 m before the line; never more than 2 % over the "
            "limit once at or below it, and down to it within 5 s from a faster start; |a| ≤ 0.55 g. "
            "`stop worst` is the stop farthest outside that window; returns are discounted "
            f"(γ {gamma}) under the recovered reward, absorbing tail included."
        )
    )
    return blocks


def _training_blocks(run: Run, evaluated: Sequence[str], figures: Path) -> list[Block]:
    """Fig. 3 of each trained policy, or a line saying what the run lacks."""
    blocks: list[Block] = []
    for name, relative in TRAINING_CURVES.items():
        source, policy = run.path(relative), ARTIFACTS[name]
        if not run.path(policy).is_file():
            blocks.append(
                Paragraph(
                    f"{name}: absent — the run has no `{policy}` (not trained yet): no training curve, "
                    "figure, summary or style row for it here."
                )
            )
            continue
        if source.is_file():
            copy = figures / source.name
            shutil.copyfile(source, copy)
            caption = f"{name} training curves (the paper's Fig. 3), from `{relative}`."
            blocks.append(Figure(copy, caption, f"{name} training curves"))
        else:
            blocks.append(Paragraph(f"{name}: no training curve (`{relative}` is absent)."))
        if name not in evaluated:
            blocks.append(Paragraph(f"{name}: trained but not evaluated (pass `--policies`)."))
    return blocks


def _girl_blocks(run: Run, figures: Path) -> list[Block]:
    path = run.path("girl.json")
    if not path.is_file():
        return [Paragraph("GIRL: absent — the run has no `girl.json`; returns are left empty.")]
    try:
        girl = json.loads(path.read_text())
        names = list(girl["weights"])
        intervals = girl.get("intervals") or [[np.nan, np.nan]] * len(names)
        paper = girl.get("paper_weights") or [np.nan] * len(names)
        table = pd.DataFrame(
            {
                "feature": names,
                "ω": [f"{girl['weights'][n]:.4f}" for n in names],
                "5 %": [_number(4)(low) for low, _ in intervals],
                "95 %": [_number(4)(high) for _, high in intervals],
                "‖J col‖ (relative)": [f"{x:.4f}" for x in girl["column_norms"]],
                "paper ω": [_number(4)(x) for x in paper],
            }
        )
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise InputError(f"{path}: not a GIRL result ({error!r})") from None
    notes = [
        f"{girl.get('feature_set', '?')} features, {girl.get('source', '?')} gradients, "
        f"{girl.get('estimator', '?')}, γ {girl.get('gamma', '?')}, {girl.get('episodes', '?')} episodes"
    ]
    if "conditioning" in girl:
        notes.append(f"conditioning σ_min/σ_max {girl['conditioning']:.3g}")
    if girl.get("dropped"):
        notes.append(f"not identifiable (Jacobian column ≈ 0): {', '.join(girl['dropped'])}")
    if girl.get("on_vertex"):
        notes.append("the weights sit on a vertex of the simplex")
    blocks: list[Block] = [Table(table), Paragraph("GIRL: " + "; ".join(notes) + ".")]
    caption = (
        "GIRL's weights with their 5–95 % bootstrap intervals (the paper's ω beside them), and the "
    )
    caption += "relative norms of the Jacobian columns (a column near 0: the data cannot identify it)."
    blocks.append(Figure(girl_figure(girl, figures / "girl_weights.png"), caption, "GIRL weights"))
    return blocks


def style_verdicts(style: pd.DataFrame) -> dict[str, str]:
    """Per policy: "like the demonstrations" or the metrics where its mean lies > 1 sd from theirs."""
    demos = style[style["policy"] == DEMOS_NAME]
    if demos.empty:
        return {}
    demo = demos.iloc[0]
    verdicts = {}
    for row in style[style["policy"] != DEMOS_NAME].itertuples(index=False):
        row = row._asdict()
        different = []
        for metric, label in STYLE_METRICS.items():
            spread = max(float(demo[f"{metric}_std"]), STYLE_TOLERANCE[metric])
            z = (row[f"{metric}_mean"] - demo[f"{metric}_mean"]) / spread
            if not np.isfinite(z) or abs(z) > 1.0:
                different.append(f"{label.split(' (')[0]} {z:+.1f} sd" if np.isfinite(z) else label)
        verdicts[row["policy"]] = "yes" if not different else "no: " + ", ".join(different)
    return verdicts


def _style_blocks(evaluation: Path) -> list[Block]:
    style = pd.read_csv(evaluation / "style.csv", dtype={"policy": str})
    if DEMOS_NAME not in set(style["policy"]):
        return [
            Paragraph(
                "Style: the run has no demonstrations (`demos.csv`), so there is nothing to compare."
            )
        ]
    verdicts = style_verdicts(style)
    table = pd.DataFrame({"driver": style["policy"], "cases": style["cases"].astype(str)})
    table["success %"] = style["success_rate"].map(PERCENT)
    digits = {"cruise_ratio": 3, "peak_braking_ms2": 2, "stop_distance_m": 2, "time_to_stop_s": 1}
    for metric, label in STYLE_METRICS.items():
        fmt = _number(digits[metric])
        table[label + " mean ± sd"] = [
            f"{fmt(m)} ± {fmt(s)}"
            for m, s in zip(style[f"{metric}_mean"], style[f"{metric}_std"], strict=True)
        ]
    table["like the demonstrations?"] = style["policy"].map(lambda p: verdicts.get(p, "—"))
    return [
        Paragraph(
            f"{int(style['cases'].iloc[0])} of the demonstrations' good episodes, spread over their "
            "start speeds, against each policy started the same way on the same road. Cruise speed is "
            "the 90th percentile of v / v_lim once at or below the limit; peak braking the largest "
            "deceleration; a policy is like the demonstrations when each mean lies within one of "
            "their standard deviations."
        ),
        Table(table),
    ]


def _worst_blocks(info: dict[str, Any], metrics: pd.DataFrame) -> list[Block]:
    frame = metrics.assign(
        has_error=metrics["error"] != "",
        stop_err=stop_error(metrics["stop_distance_m"]).fillna(np.inf),
    )
    arguments = {p["name"]: p["argument"] for p in info["policies"]}
    worst = []
    for _, rows in frame.groupby("policy", sort=False):
        ordered = rows.sort_values(
            ["has_error", "success", "return", "stop_err"],
            ascending=[False, True, True, False],
            na_position="last",
            kind="stable",
        )
        worst.append(ordered.head(WORST_CASES))
    table = pd.concat(worst)

    def why(row: pd.Series) -> str:
        if row["error"]:
            return row["error"][:120]
        parts = {"stop window": "stopped_in_window", "speed": "speed_ok", "comfort": "comfort_ok"}
        failed = [name for name, column in parts.items() if not row[column]]
        return "fails " + ", ".join(failed) if failed else "succeeds (lowest return)"

    shown = _formatted(
        table,
        {
            "policy": ("policy", TEXT),
            "case_id": ("case", TEXT),
            "outcome": ("outcome", TEXT),
            "stop_distance_m": ("stop (m)", _number(2)),
            "peak_abs_a_ms2": ("peak |a| (m/s²)", _number(2)),
            "peak_overspeed": ("overspeed %", _number(1, 100.0)),
            "return": ("return", _number(2)),
        },
    )
    shown["why"] = [why(row) for _, row in table.iterrows()]
    commands = [
        f"apprentice replay --run {info['run']} --policy {arguments.get(policy, policy)} "
        f"--case {case} --batch {info['batch']}"
        for policy, case in zip(table["policy"], table["case_id"], strict=True)
    ]
    return [
        Paragraph(
            f"Per policy the {WORST_CASES} worst cases: errors first, then failures, then the lowest "
            "returns. Each command replays its case and writes a SUMO FCD trajectory and a plot."
        ),
        Table(shown),
        Code("\n".join(commands)),
    ]


def _header(run: Run, info: dict[str, Any], metrics: pd.DataFrame) -> list[Block]:
    families = ", ".join(
        f"{family} {len(metrics[(metrics['family'] == family)]) // max(1, metrics['policy'].nunique())}"
        for family in family_order(metrics["family"])
    )
    policies = ", ".join(f"`{p['name']}` ({p['source']})" for p in info["policies"])
    reward = f"`{info['reward']}`" if info.get("reward") else "none (no girl.json)"
    return [
        Paragraph(
            f"Run `{run.folder}`; batch `{info['batch_name']}` (`{info['batch']}`): {info['cases']} "
            f"cases per policy ({families}). Policies: {policies}. Reward: {reward}. Evaluated in "
            f"{info['wall_s']:.1f} s on {info['workers']} workers."
        )
    ]


def build_blocks(run: Run, evaluation: Path, figures: Path) -> list[Block]:
    """Everything the report says, in order; writes its figures into `figures`."""
    info = _read_evaluation(evaluation)
    metrics = info["metrics"]
    evaluated = [p["name"] for p in info["policies"]]
    blocks: list[Block] = _header(run, info, metrics)
    blocks += [Heading("Summary: seen and unseen families"), *_summary_blocks(evaluation)]
    blocks += [
        Heading("Distance vs velocity and acceleration (Fig. 4/5)"),
        *_policy_figures(evaluation, metrics, figures),
    ]
    blocks += [Heading("Training (Fig. 3)"), *_training_blocks(run, evaluated, figures)]
    blocks += [Heading("Recovered reward (GIRL)"), *_girl_blocks(run, figures)]
    blocks += [
        Heading("Style: does the learned driver drive like the one it learned from?"),
        *_style_blocks(evaluation),
    ]
    blocks += [Heading("Worst cases"), *_worst_blocks(info, metrics)]
    errors = metrics[metrics["error"] != ""]
    if not errors.empty:
        columns = {"policy": "policy", "case_id": "case", "scenario": "scenario", "error": "error"}
        table = _formatted(errors, {name: (label, TEXT) for name, label in columns.items()})
        blocks += [Heading("Failed cases"), Table(table)]
    return blocks


def write_report(run: Run, evaluation: str | Path, out: str | Path) -> tuple[Path, Path]:
    """Write `out/report.html` (self-contained) and `out/report.md` (figures in `out/figures/`)."""
    evaluation, out = Path(evaluation), Path(out)
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    blocks = build_blocks(run, evaluation, figures)
    title = f"apprentice-drive evaluation: {run.folder.name}"
    markdown = atomic_write(out / "report.md", lambda f: f.write(render_markdown(title, blocks, out)))
    page = atomic_write(out / "report.html", lambda f: f.write(render_html(title, blocks)))
    return page, markdown
