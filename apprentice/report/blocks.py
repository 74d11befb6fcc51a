"""A document as a list of blocks (headings, paragraphs, code, tables, figures) and its two renderings.

The evaluation report is written twice from one list of blocks, so that the two cannot drift apart: as
a self-contained HTML page (figures embedded as base64 PNG data URIs, no outside resources, so the file
can be mailed or archived alone) and as its Markdown twin (figures linked as PNG files beside it).
Tables hold already formatted cells; `number` and `formatted` make them, so that both renderings print
the same digits. `markdown_table` is also the Markdown table of `apprentice validate`.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Heading:
    """A section title; `level` 2 is a section (the page title is level 1)."""

    text: str
    level: int = 2


@dataclass(frozen=True)
class Paragraph:
    """Text with `code` spans."""

    text: str


@dataclass(frozen=True)
class Code:
    """A shell snippet, printed verbatim."""

    text: str


@dataclass(frozen=True)
class Table:
    """A table of already formatted cells."""

    frame: pd.DataFrame


@dataclass(frozen=True)
class Figure:
    """A PNG file already written (embedded in the HTML, linked from the Markdown)."""

    path: Path
    caption: str
    """What it shows (both renderings print it under the figure)."""
    alt: str
    """A short description for the image's alt text."""


Block = Heading | Paragraph | Code | Table | Figure


def _inline_html(text: str) -> str:
    """`text` escaped for HTML, its `code` spans as <code> elements."""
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


def markdown_table(frame: pd.DataFrame, digits: int = 3) -> str:
    """`frame` as a GitHub Markdown table: floats rounded to `digits` decimals, and `|` escaped and line
    breaks flattened so that every cell stays one cell (the header too)."""

    def cell(value: Any) -> str:
        text = f"{value:.{digits}f}" if isinstance(value, float) else str(value)
        return text.replace("|", "\\|").replace("\n", " ")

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
            parts.append(markdown_table(block.frame))
        else:
            parts.append(
                f"![{block.alt}]({block.path.relative_to(folder).as_posix()})\n\n*{block.caption}*"
            )
    return "\n\n".join(parts) + "\n"


# -- formatting -------------------------------------------------------------------------------------


def number(digits: int, scale: float = 1.0) -> Callable[[Any], str]:
    """A formatter: the value × `scale` with `digits` decimals; – for none or NaN, ±∞ for infinities."""

    def format_(value: Any) -> str:
        if value is None or (isinstance(value, float) and not np.isfinite(value)):
            return "–" if value is None or np.isnan(value) else ("∞" if value > 0 else "−∞")
        return f"{float(value) * scale:.{digits}f}"

    return format_


def formatted(frame: pd.DataFrame, columns: dict[str, tuple[str, Callable[[Any], str]]]) -> pd.DataFrame:
    """The chosen columns, renamed to their labels and formatted to strings."""
    return pd.DataFrame({label: frame[name].map(fmt) for name, (label, fmt) in columns.items()})


TEXT = str
"""The formatter for cells that are text already."""
PERCENT = number(0, 100.0)
"""A rate in [0, 1] as a whole percentage."""
