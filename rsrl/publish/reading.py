"""Tables for reading on a page: headers in words with the paper's symbols and units, numbers
rounded to what they mean (`rsrl.publish.tables`), a CI as ``[low, high]``, a censored time in
words, verdicts in their colours, long tables folded after their first rows.

The pages and the index show every table through `table_view`; it needs no plotting library,
so the index is written without loading one.
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from rsrl.model.config import METHOD_NAMES, PARAMETERS
from rsrl.publish import tables
from rsrl.statistics import claims

HEADERS: Mapping[str, str] = {
    **{name: parameter.symbol for name, parameter in PARAMETERS.items()},
    "shortest_path": "L* (steps)",
    "learn_episodes": "learning episodes per run",
    "converged_fraction": "near-optimal: share of runs that reach it",
    "median_convergence_episode": "near-optimal: median learning episode",
    "median_steps_to_convergence": "near-optimal: median steps incl. shallow trials",
    "settled_fraction": "settling: share of runs that reach it",
    "median_settling_episode": "settling: median learning episode",
    "median_steps_to_settling": "settling: median steps incl. shallow trials",
    "mean_rule_steps": "shallow-trial steps per run (mean)",
    "mean_return": "return per learning episode (mean)",
    "final_return": "return, last learning episodes (mean)",
    "optimal_return": "optimal return",
    "mean_total_steps": "steps per run incl. shallow trials (mean)",
    "median_route_excess": "final route − L* (median, steps)",
    "optimal_route_fraction": "final route is a shortest path (share of runs)",
    "metric": "difference in",
    "estimate": "median difference (first − second)",
    "treatment_censored": "censored runs (first)",
    "control_censored": "censored runs (second)",
    "count": "counted in",
    "p_supports_holm": "p, claim (Holm)",
    "p_opposes_holm": "p, opposite (Holm)",
    "p_supports": "p, claim",
    "p_opposes": "p, opposite",
}
"""Column headers in words, with the paper's symbols and units, for the columns of the
package's tables (any other column is shown with its underscores as spaces)."""
VALUES: Mapping[str, str] = {
    "convergence_episode": "learning episodes to near-optimal",
    "steps_to_convergence": "steps to near-optimal, incl. shallow trials",
    "settling_episode": "learning episodes to settling",
    "steps_to_settling": "steps to settling, incl. shallow trials",
}
"""Cell texts in words for the metric names some tables hold."""
KINDS: Mapping[str, tables.Kind] = {
    "estimate": "mean_count", "walks": "count", "95th percentile": "mean_count",
    "reached within 10·L*": "fraction", "reached within 100·L*": "fraction",
}  # fmt: skip
"""Reading kinds for columns whose name alone does not tell `rsrl.publish.tables` (a median
paired difference in episodes or steps, and the rule-walk statistics of the Fig. 1 page)."""
SHOWN_ROWS = 12
"""A longer table shows this many rows, the whole table folded under them."""
_NOT_REACHED = (
    ("settl", "not settled"),
    ("conver", "not converged"),
    ("near-optimal", "not converged"),
)
VERDICT_STYLE = {
    claims.REPRODUCED: "background:#0072b2;color:white",
    claims.CONTRADICTED: "background:#d55e00;color:white",
    claims.INCONCLUSIVE: "background:#e4e4e4;color:#333",
}
"""Each verdict's cell style, in the order verdicts are listed."""
_TABLE_STYLE = """<style>
.rsrl-table table { border-collapse: collapse; font-size: 12px; margin: .5rem 0; max-width: 100%; }
.rsrl-table th, .rsrl-table td { border: 1px solid #ddd; padding: .2rem .35rem; }
.rsrl-table th { white-space: normal; max-width: 8.5rem; vertical-align: bottom;
  text-align: left; font-weight: 600; }
.rsrl-table td { white-space: nowrap; text-align: right; }
.rsrl-table td.text { white-space: normal; text-align: left; max-width: 22rem; }
.rsrl-table details summary { cursor: pointer; font-size: 12px; }
</style>"""


@dataclass(frozen=True)
class ReadingTable:
    """A table as people read it (HTML in a notebook): words for headers, rounded numbers, CIs
    as ``[low, high]``, censored values in words, long tables folded after their first rows."""

    headers: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    kinds: tuple[str, ...]
    shown: int = SHOWN_ROWS
    summary: str = ""
    """What the fold's handle says (default: "all N rows")."""

    def _repr_html_(self) -> str:
        head = "".join(f"<th>{html.escape(h)}</th>" for h in self.headers)

        def table(rows: Sequence[tuple[str, ...]]) -> str:
            body = "".join(
                "<tr>" + "".join(_cell(text, kind) for text, kind in zip(row, self.kinds,
                                                                        strict=True)) + "</tr>"
                for row in rows
            )  # fmt: skip
            return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"

        if len(self.rows) <= self.shown * 3 // 2:
            return f"<div class='rsrl-table'>{_TABLE_STYLE}{table(self.rows)}</div>"
        first = table(self.rows[: self.shown]) if self.shown else ""
        return (
            f"<div class='rsrl-table'>{_TABLE_STYLE}{first}"
            f"<details><summary>{html.escape(self.summary or f'all {len(self.rows)} rows')}"
            f"</summary>{table(self.rows)}</details>"
            "</div>"
        )


def _cell(text: str, kind: str) -> str:
    """One table cell: text left and wrapped, numbers right; a verdict in its colour."""
    style = VERDICT_STYLE.get(text)
    if style is not None:
        return f"<td class='text' style='{style}'>{html.escape(text)}</td>"
    return f"<td class='{'text' if kind == 'text' else 'number'}'>{html.escape(text)}</td>"


def _flat(name: object) -> str:
    """A column name as text: a pivoted (endpoint, count) pair joined by " · "."""
    if isinstance(name, tuple):
        return " · ".join(str(part) for part in name if str(part))
    return str(name)


def _not_reached(name: str) -> str:
    """What an infinite value of column `name` means: the runs never got there."""
    words = name.lower().replace("_", " ")
    return next((text for key, text in _NOT_REACHED if key in words), "not reached")


def _number(value: float, kind: str, name: str, unrounded: float | None = None) -> str:
    """A rounded value of `kind` as text: whole counts with thousands separators, means and
    returns to one decimal, fractions to three (one whose `unrounded` value is below 0.001, a
    p-value say, as ``< 0.001``)."""
    if not np.isfinite(value):
        return "–" if np.isnan(value) else _not_reached(name)
    if kind == "parameter":
        return tables.format_number(value)
    if kind == "fraction" and unrounded is not None and 0 < unrounded < 0.001:
        return "< 0.001"
    decimals = tables.DECIMALS.get(kind, tables.DECIMALS["real"])
    return f"{value:,.{decimals}f}".replace("-", "−")


def _interval(low: float, high: float, kind: str, name: str) -> str:
    """``[low, high]``; an open upper end (infinite) as ``[low, ∞)``."""
    if not np.isfinite(low) and not np.isfinite(high):
        return "–" if np.isnan(low) else _not_reached(name)
    if not np.isfinite(high):
        return f"[{_number(low, kind, name)}, ∞)"
    return f"[{_number(low, kind, name)}, {_number(high, kind, name)}]"


def _text(value: object, name: str) -> str:
    """A text cell in words: a method's name, a swept parameter's symbol, a metric's words."""
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "–"
    text = str(value)
    if text in METHOD_NAMES:
        return METHOD_NAMES[text]
    if name == "parameter":
        return ", ".join(PARAMETERS[p].symbol if p in PARAMETERS else p for p in text.split(", "))
    return VALUES.get(text, text)


def _is_low(name: str) -> bool:
    return name.lower().replace(" ", "_").endswith("ci_low")


def table_view(
    table: pd.DataFrame,
    drop: Sequence[str] = ("experiment", "config_id"),
    shown: int = SHOWN_ROWS,
    summary: str = "",
) -> ReadingTable:
    """`table` for reading on a page, by the export's reading conventions (`rsrl.publish.tables`).

    Without the row index and the `drop` columns; headers in words with symbols and units
    (`HEADERS`); whole episodes and steps, means and returns to one decimal, fractions to
    three; a CI's two bound columns as one ``[low, high]`` column; an infinite time (half or
    more runs censored) as "not converged" (or "not settled", "not reached"); a table longer
    than 1.5 × `shown` rows shows `shown` of them, the whole table folded under them (its
    handle saying `summary`); ``shown=0`` folds the whole table.
    """
    frame = table.drop(columns=list(drop), errors="ignore")
    if isinstance(frame.columns, pd.MultiIndex):
        frame = frame.set_axis([_flat(c) for c in frame.columns], axis=1)
    frame = frame.reset_index(drop=True)
    kinds = {**tables.column_kinds(frame), **{c: KINDS[c] for c in frame.columns if c in KINDS}}
    rounded = tables.round_for_reading(frame)
    names = [str(c) for c in frame.columns]
    headers, columns, column_kinds = [], [], []
    skip = set()
    for k, name in enumerate(names):
        if k in skip:
            continue
        values = rounded[frame.columns[k]]
        kind = kinds[frame.columns[k]]
        following = names[k + 1] if k + 1 < len(names) else ""
        if _is_low(name) and following.lower().replace(" ", "_").endswith("ci_high"):
            estimate = names[k - 1] if k else name
            kind = kinds[frame.columns[k - 1]] if k else kind
            bounds = frame[frame.columns[k : k + 2]].to_numpy(dtype=float)
            columns.append([
                _interval(tables.round_value(lo, kind), tables.round_value(hi, kind), kind,
                          estimate)
                for lo, hi in bounds
            ])  # fmt: skip
            headers.append("95 % CI")
            column_kinds.append(kind)
            skip.add(k + 1)
            continue
        if kind == "text":
            texts = [_text(v, name) for v in values]
        else:
            unrounded = frame[frame.columns[k]].astype(float)
            texts = [
                _number(float(v), kind, name, float(u))
                for v, u in zip(values.astype(float), unrounded, strict=True)
            ]
        columns.append(texts)
        headers.append(HEADERS.get(name, name.replace("_", " ")))
        column_kinds.append(kind)
    rows = tuple(zip(*columns, strict=True)) if columns else ()
    return ReadingTable(tuple(headers), tuple(rows), tuple(column_kinds), shown, summary)


def comparison_view(comparison: pd.DataFrame) -> ReadingTable:
    """`summaries.method_comparison` for reading: map, metric, pairs, censored, estimate, CI."""
    return table_view(comparison, drop=("experiment", "treatment", "control", "statistic"))
