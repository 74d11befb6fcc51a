"""A sweep's report: its finished trials' evaluation summaries (`summary.csv`, per policy and family)
side by side, and for each swept key the mean and spread over the other keys' values (the seeds, for
a key swept with seeds) of the key metrics, as tables and one figure.

    runs/<sweep>/report/trials.csv     every trial's summary rows, with the trial's grid values
    runs/<sweep>/report/by_<key>.csv   per value of the key (`*` as `all`), policy, family: mean, std
    runs/<sweep>/report/report.md      those tables, the failed trials, the figure
    runs/<sweep>/report/success.png    success rate per value of each key and policy (mean ± std)
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from apprentice.report.blocks import markdown_table
from apprentice.report.build import REPORT_MARKER
from apprentice.sweep.grid import slug
from sumo_net.files import atomic_write, check_owned, save_figure, write_csv, write_folder

METRICS = ("success_rate", "stop_distance_mean_m", "peak_abs_a_max_ms2", "return_mean")
"""The columns of each trial's summary.csv that the report compares (success as a fraction, m, m/s²)."""
SHOWN = ("success_rate_mean", "success_rate_std", "stop_distance_mean_m_mean", "return_mean_mean")
"""report.md's columns of the by-key tables (the CSVs hold every metric's mean and std)."""


def trial_rows(out: Path, status: dict[str, Any], keys: list[str]) -> pd.DataFrame:
    """Every finished trial's summary.csv rows, with its name and grid values as columns."""
    frames = []
    for name, entry in status.items():
        summary = out / name / "evaluation" / "summary.csv"
        if entry.get("status") == "done" and summary.is_file():
            frame = pd.read_csv(summary)
            for key in keys:
                frame.insert(0, key, str(entry["values"][key]))
            frame.insert(0, "trial", name)
            frames.append(frame)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def by_key(rows: pd.DataFrame, key: str) -> pd.DataFrame:
    """Per value of `key`, policy and family: each metric's mean and standard deviation over the
    trials with that value (ddof 1; NaN with one trial), and the number of trials."""
    groups = rows.groupby([key, "policy", "family"], sort=False)
    table = groups[list(METRICS)].agg(["mean", "std"])
    table.columns = [f"{metric}_{stat}" for metric, stat in table.columns]
    table.insert(0, "trials", groups["trial"].nunique())
    return table.reset_index()


def success_figure(tables: dict[str, pd.DataFrame], out: Path) -> Path:
    """One panel per swept key: the success rate (all families) per value and policy, mean ± std."""
    fig, axes = plt.subplots(1, len(tables), figsize=(5.0 * len(tables), 3.6), squeeze=False)
    for ax, (key, table) in zip(axes[0], tables.items(), strict=True):
        overall = table[table["family"] == "all"]
        values = list(dict.fromkeys(overall[key]))
        policies = list(dict.fromkeys(overall["policy"]))
        width = 0.8 / max(1, len(policies))
        for i, policy in enumerate(policies):
            mine = overall[overall["policy"] == policy].set_index(key).reindex(values)
            x = np.arange(len(values)) + (i - (len(policies) - 1) / 2) * width
            std = mine["success_rate_std"].fillna(0.0)
            ax.bar(x, mine["success_rate_mean"], width, yerr=std, capsize=3, label=policy)
        ax.set_xticks(np.arange(len(values)), values)
        ax.set_xlabel(key)
        ax.set_ylabel("success rate")
        ax.set_ylim(0.0, 1.05)
    axes[0][0].legend(fontsize="small")
    fig.tight_layout()
    return save_figure(fig, out)


def _earlier_sweep_report(folder: Path) -> bool:
    """Whether `folder`, unmarked, is a sweep report made before `REPORT_MARKER` existed: report.md
    and only the files `write_sweep_report` writes."""
    names = {p.name for p in folder.iterdir()}
    made = {"report.md", "trials.csv", "success.png"}
    return "report.md" in names and all(n in made or re.fullmatch(r"by_.+\.csv", n) for n in names)


def check_sweep_report(out: Path) -> None:
    """Refuse, before any trial runs, a `out`/report that `write_sweep_report` may not replace."""
    check_owned(out / "report", REPORT_MARKER, "apprentice sweep", _earlier_sweep_report)


def write_sweep_report(
    out: Path, status: dict[str, Any], grid: dict[str, list[Any]], title: str
) -> Path:
    """Write the sweep's report as `out`/report, whole (`sumo_net.files.write_folder`: it replaces
    only a report folder); returns report.md's path. Call it holding the sweep's lock."""
    keys = list(grid)
    rows = trial_rows(out, status, keys)
    failed = {name: e["error"] for name, e in status.items() if e.get("status") != "done"}
    lines = [
        f"# Sweep {title}",
        "",
        f"{len(status) - len(failed)} trials finished, {len(failed)} failed.",
    ]
    lines += [f"- failed: {name}: {error}" for name, error in failed.items()]

    def write(folder: Path) -> None:
        folder.chmod(0o755)  # a staging folder is private (mkdtemp); the report is not
        if not rows.empty:
            write_csv(folder / "trials.csv", rows)
            tables = {key: by_key(rows, key) for key in keys}
            for key, table in tables.items():
                write_csv(folder / f"by_{slug(key.replace('*', 'all'))}.csv", table)
                shown = table[[key, "policy", "family", "trials", *SHOWN]]
                lines.extend(["", f"## By {key} (mean and std over the other keys' values)", ""])
                lines.append(markdown_table(shown))
            success_figure(tables, folder / "success.png")
            lines.extend(["", "![success rate per swept value](success.png)"])
        text = "\n".join(lines) + "\n"
        atomic_write(folder / "report.md", lambda f: f.write(text))

    write_folder(out / "report", write, REPORT_MARKER, "apprentice sweep")
    return out / "report" / "report.md"
