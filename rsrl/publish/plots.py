"""Figures: learning curves, convergence per configuration, maps, the paper's two-panel layout.

Plot functions draw on the axis they are given (``ax=None`` makes one), return it, and never read
files or run experiments; they take the frames of `rsrl.statistics.summaries`. Colours come from
seaborn's colour-blind palette (`style.PALETTE_COLOURS`). `save_figure` writes PNG, SVG and PDF
that are byte-identical run to run.
"""

from __future__ import annotations

import io
import itertools
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from string import ascii_lowercase
from typing import Any
from weakref import WeakKeyDictionary

import matplotlib as mpl
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.axis import Axis
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine
from matplotlib.text import Text
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import Bbox

from rsrl.publish import style
from rsrl.publish.figure_files import FIGURE_FORMATS, PNG_DPI, FigureJob, write_files
from rsrl.statistics.summaries import optimal_return

BAND_ALPHA = 0.25
"""Opacity of confidence bands."""
_SOURCE_KEY = {"png": "Source", "svg": "Source", "pdf": "Subject"}
"""The metadata entry that names a figure's data, per format."""
_X_LABELS = {
    "learn_episode": "learning episode",
    "mean_cumulative_steps": "environment steps, incl. shallow trials (mean over runs)",
}

Point = tuple[int, int]
Label = str | Mapping[str, str]


def _axes(ax: Axes | None) -> Axes:
    return ax if ax is not None else plt.subplots()[1]


def _text(value: object) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _labels(frame: pd.DataFrame, label: Label) -> dict[str, str]:
    """Legend text per config_id, in order of appearance: a column's value or a mapping."""
    configs = frame.drop_duplicates("config_id")
    if isinstance(label, str):
        return dict(zip(configs["config_id"], map(_text, configs[label]), strict=True))
    return {config_id: label[config_id] for config_id in configs["config_id"]}


def _legend(ax: Axes, label: Label) -> None:
    if ax.get_legend_handles_labels()[0]:
        title = label if isinstance(label, str) and label != "config_id" else None
        ax.legend(title=title, fontsize="small")


def plot_learning_curves(
    curves: pd.DataFrame,
    *,
    label: Label = "config_id",
    x: str = "learn_episode",
    ax: Axes | None = None,
) -> Axes:
    """Mean return per learning episode with its CI band, one line per configuration.

    `curves` is a frame of `rsrl.statistics.summaries.learning_curves`. `label` names each line by a
    column's value (that column then titles the legend) or by a mapping from config_id. `x` is
    ``"learn_episode"`` or ``"mean_cumulative_steps"`` (sample efficiency in environment steps,
    shallow trials included). The optimal return of each map present is a dashed line.
    """
    ax = _axes(ax)
    labels = _labels(curves, label)
    colours = style.colours(len(labels))
    for (config_id, text), colour in zip(labels.items(), colours, strict=True):
        curve = curves[curves["config_id"] == config_id]
        ax.plot(curve[x], curve["mean_return"], color=colour, label=text)
        ax.fill_between(curve[x], curve["ci_low"], curve["ci_high"], color=colour, alpha=BAND_ALPHA)
    optimal = np.unique(
        optimal_return(curves["shortest_path"], curves["r_goal"], curves["r_learn_step"])
    )
    for k, value in enumerate(optimal):
        text = "optimal return" if k == 0 else None
        ax.axhline(value, color="0.3", linestyle="--", linewidth=1, label=text)
    ax.set_xlabel(_X_LABELS.get(x, x))
    ax.set_ylabel("return (mean over runs, 95% CI)")
    _legend(ax, label)
    return ax


def plot_convergence(
    summary: pd.DataFrame,
    *,
    label: Label = "config_id",
    reached: str = "converged_fraction",
    ax: Axes | None = None,
) -> Axes:
    """Median convergence episode per configuration with its 95 % CI, censoring drawn as such.

    `summary` is a frame of `rsrl.statistics.summaries.config_summary`. The axis starts at 0
    episodes and ends a little above the censoring limit, the runs' last learning episode
    (dotted, its tick marked "(end)"). A median that is infinite (half or more of the runs
    never converged) is a hollow triangle at the limit with an arrow upwards: it lies beyond
    the runs. A CI whose upper end is infinite is drawn dashed up to the limit with the same
    arrow: it is open. Beside each
    point, how many runs reached the endpoint (the `reached` column as a share of ``runs``).
    """
    ax = _axes(ax)
    labels = _labels(summary, label)
    colours = style.colours(len(labels))
    limit = float(summary["learn_episodes"].max())
    columns = ["median_convergence_episode", "ci_low", "ci_high"]
    for k, (row, colour) in enumerate(zip(summary.itertuples(), colours, strict=True)):
        median, low, high = (float(getattr(row, c)) for c in columns)
        _censored_interval(ax, k, median, low, high, limit, colour)
        if reached in summary:
            ax.annotate(
                _reached_text(getattr(row, reached), getattr(row, "runs", None)),
                (k, min(median, limit)), xytext=(9, 0), textcoords="offset points",
                va="center", fontsize="small", color="0.25",
            )  # fmt: skip
    _limit_axis(ax, limit)
    ax.set_xlim(-0.5, len(labels) - 0.5)
    ax.set_xticks(range(len(labels)), list(labels.values()))
    if isinstance(label, str) and label != "config_id":
        ax.set_xlabel(label)
    ax.set_ylabel("convergence episode (median, 95% CI)")
    return ax


def _limit_axis(ax: Axes, limit: float) -> None:
    """A y axis from 0 to just above `limit`, the runs' end: a dotted line there and a tick
    labelled ``600 (end)``; regular ticks too close under it are left out."""
    ax.axhline(limit, color="0.3", linestyle=":", linewidth=1)
    ticks = [t for t in MaxNLocator(nbins=6, integer=True).tick_values(0, limit) if t < limit * 0.9]
    ax.set_yticks([*ticks, limit], [f"{t:g}" for t in ticks] + [f"{limit:g} (end)"])
    ax.set_ylim(0, limit * CENSORED_HEADROOM)


CENSORED_HEADROOM = 1.12
"""The top of a convergence axis over the censoring limit: room for the arrows above it."""


def _reached_text(fraction: float, runs: float | None) -> str:
    """``96/100 reached`` (or ``96% reached`` when the number of runs is unknown)."""
    if runs is None or not np.isfinite(runs):
        return f"{fraction:.0%} reached"
    return f"{round(fraction * runs):d}/{int(runs)} reached"


def _censored_interval(
    ax: Axes,
    x: float,
    median: float,
    low: float,
    high: float,
    limit: float,
    colour: object,
    point: bool = True,
) -> None:
    """A median with its CI at `x`; what lies beyond `limit` (infinite) is drawn as open. A
    finite median is a dot unless `point` is False (its line marks it)."""
    arrow = {"arrowstyle": "-|>", "color": colour, "linewidth": 1.0, "shrinkA": 0, "shrinkB": 0}
    top = limit * (1 + (CENSORED_HEADROOM - 1) * 0.8)
    if np.isfinite(low):
        ax.plot([x, x], [low, min(high, limit)], color=colour, linewidth=1.2,
                linestyle="-" if np.isfinite(high) else "--")  # fmt: skip
        ends = [low, high] if np.isfinite(high) else [low]
        ax.plot([x] * len(ends), ends, "_", color=colour, markersize=9, markeredgewidth=1.2)
    if not (np.isfinite(high) and np.isfinite(median)):
        ax.annotate("", xy=(x, top), xytext=(x, limit), arrowprops=arrow)
    if np.isfinite(median):
        if point:
            ax.plot([x], [median], "o", color=colour)
    else:
        ax.plot([x], [limit], "^", color=colour, markerfacecolor="none", markersize=7)


def plot_convergence_grid(
    summary: pd.DataFrame,
    *,
    x: str,
    hue: str,
    names: Mapping[object, str] | None = None,
    ax: Axes | None = None,
) -> Axes:
    """Median convergence episode with its CI against a numeric parameter `x`: one line and
    one colour per value of `hue`, named in a legend (`names`: value -> text).

    For a sweep of two parameters (e.g. Ep_rule × rules), where one label per configuration
    would crowd the axis. The values of `x` are evenly spaced in increasing order (a grid that
    is fine in one place stays readable); points of different `hue` are set slightly apart so
    that their error bars do not hide each other; censored medians and open CIs are drawn as in
    `plot_convergence`, on the same axis from 0 to the runs' end.
    """
    ax = _axes(ax)
    groups = list(dict.fromkeys(summary[hue]))
    colours = style.colours(len(groups))
    limit = float(summary["learn_episodes"].max())
    values = np.sort(summary[x].unique())
    position = {value: k for k, value in enumerate(values)}
    columns = ["median_convergence_episode", "ci_low", "ci_high"]
    for k, (group, colour) in enumerate(zip(groups, colours, strict=True)):
        rows = summary[summary[hue] == group].sort_values(x)
        offset = (k - (len(groups) - 1) / 2) * 0.15
        xs = rows[x].map(position).to_numpy(float) + offset
        medians = rows["median_convergence_episode"].to_numpy(float)
        ax.plot(xs, np.where(np.isfinite(medians), medians, np.nan), "o-", color=colour,
                linewidth=1.0, label=(names or {}).get(group, _text(group)))  # fmt: skip
        for at, bounds in zip(xs, rows[columns].to_numpy(float), strict=True):
            _censored_interval(ax, at, *bounds, limit, colour, point=False)
    _limit_axis(ax, limit)
    ax.set_xticks(range(len(values)), [_text(v) for v in values])
    ax.set_xlabel(x)
    ax.set_ylabel("convergence episode (median, 95% CI)")
    ax.legend(fontsize="small")
    return ax


def plot_survival(
    survival: pd.DataFrame, *, label: Label = "config_id", ax: Axes | None = None
) -> Axes:
    """Kaplan–Meier curves: the fraction of runs that have not reached an endpoint yet.

    `survival` has one row per configuration and event time (columns config_id, time,
    survival, as `rsrl.publish.figures.survival_frame` builds it, starting at time 0 with survival
    1); a curve that stays above 0 at the end has censored runs.
    """
    ax = _axes(ax)
    labels = _labels(survival, label)
    colours = style.colours(len(labels))
    for (config_id, text), colour in zip(labels.items(), colours, strict=True):
        curve = survival[survival["config_id"] == config_id]
        ax.step(curve["time"], curve["survival"], where="post", color=colour, label=text)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("learning episode")
    ax.set_ylabel("runs not yet at the endpoint (Kaplan–Meier)")
    _legend(ax, label)
    return ax


VERDICT_COLOURS = {"reproduced": "#0072b2", "inconclusive": "#bbbbbb", "contradicted": "#d55e00"}
"""Colours of the three verdicts (colour-blind safe: blue, grey, vermilion)."""


def plot_verdicts(
    table: pd.DataFrame, *, rows: Sequence[str], columns: Sequence[str], ax: Axes | None = None
) -> Axes:
    """A grid of verdicts: a row per claim row (`rows` columns joined), a column per `columns`.

    `table` holds verdict texts in `columns` (e.g. the tolerance columns of a sensitivity
    table); each cell is coloured by its verdict and named in the legend.
    """
    ax = _axes(ax)
    names = list(VERDICT_COLOURS)
    codes = table[list(columns)].apply(lambda column: column.map(names.index)).to_numpy(float)
    ax.imshow(codes, cmap=ListedColormap(list(VERDICT_COLOURS.values())), vmin=0, vmax=2,
              aspect="auto", interpolation="nearest")  # fmt: skip
    labels = table[list(rows)].astype(str).agg(" · ".join, axis=1)
    ax.set_yticks(range(len(table)), list(labels), fontsize="small")
    ax.set_xticks(range(len(columns)), list(columns))
    for name, colour in VERDICT_COLOURS.items():
        ax.plot([], [], "s", color=colour, label=name)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    return ax


def plot_map(
    blocked: np.ndarray,
    start: Point,
    goal: Point,
    paths: Mapping[str, Sequence[Point]] | None = None,
    *,
    ax: Axes | None = None,
) -> Axes:
    """A grid map: obstacles dark, origin lower-left (y up), start red and goal green dots.

    `blocked[y, x]` is True for obstacles; `start`, `goal` and the cells of each path in `paths`
    (drawn as lines through cell centres, named in the legend) are (x, y).
    """
    ax = _axes(ax)
    paths = dict(paths or {})
    _obstacles(ax, blocked)
    for (name, path), colour in zip(paths.items(), style.colours(len(paths)), strict=True):
        cells = np.asarray(path, dtype=float).reshape(-1, 2)
        ax.plot(cells[:, 0], cells[:, 1], color=colour, linewidth=2, label=name)
    _map_frame(ax, blocked.shape, start, goal, legend={"ncol": 2 + len(paths)})
    return ax


def _obstacles(ax: Axes, blocked: np.ndarray) -> tuple[float, float, float, float]:
    """Obstacles dark on white, cell (x, y) centred on (x, y), origin lower-left; the extent."""
    height, width = blocked.shape
    extent = (-0.5, width - 0.5, -0.5, height - 0.5)
    ax.imshow(np.asarray(blocked, dtype=int), origin="lower", cmap=ListedColormap(["white", "0.2"]),
              vmin=0, vmax=1, extent=extent, interpolation="nearest")  # fmt: skip
    return extent


def _map_frame(
    ax: Axes, shape: tuple[int, ...], start: Point, goal: Point, legend: Mapping[str, object]
) -> None:
    """Start and goal marked, the grid's whole cells on equal axes, a legend under the map."""
    height, width = shape
    ax.plot([start[0]], [start[1]], "o", color="red", markersize=8, label="start")
    ax.plot([goal[0]], [goal[1]], "o", color="green", markersize=8, label="goal")
    ax.set_aspect("equal")
    ax.set_xlim(-0.5, width - 0.5)
    ax.set_ylim(-0.5, height - 0.5)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), **legend)


def plot_run_on_map(
    blocked: np.ndarray,
    start: Point,
    goal: Point,
    visits: np.ndarray,
    route: Sequence[Point],
    trial: Sequence[Point] | None = None,
    *,
    ax: Axes | None = None,
) -> Axes:
    """One run on its map: the shallow trials' visits per cell as a heat map (log scale,
    obstacles dark, unvisited cells white), one trial's path thin and dashed, and the final
    greedy route drawn over them; start and goal as in `plot_map`.

    `visits[y, x]` counts the trials' visits of cell (x, y); `route` and `trial` are cells
    (x, y). A colour bar says how many visits each colour is.
    """
    ax = _axes(ax)
    extent = _obstacles(ax, blocked)
    counts = np.where(blocked | (visits == 0), np.nan, visits.astype(float))
    if np.isfinite(counts).any():
        image = ax.imshow(counts, origin="lower", cmap="YlOrRd", extent=extent,
                          interpolation="nearest", norm=mpl.colors.LogNorm(
                              vmin=1, vmax=max(float(np.nanmax(counts)), 2.0)))  # fmt: skip
        ax.figure.colorbar(image, ax=ax, shrink=0.8, label="shallow-trial visits per cell")
    if trial is not None and len(trial) > 1:
        cells = np.asarray(trial, dtype=float)
        ax.plot(cells[:, 0], cells[:, 1], color="0.35", linewidth=0.8, linestyle="--",
                label="last shallow trial")  # fmt: skip
    cells = np.asarray(route, dtype=float).reshape(-1, 2)
    reached = len(route) > 0 and tuple(route[-1]) == tuple(goal)
    ax.plot(cells[:, 0], cells[:, 1], color="#0072b2", linewidth=2.2,
            label=f"final greedy route ({len(route) - 1} steps)" if reached
            else "final greedy route (does not reach the goal)")  # fmt: skip
    _map_frame(ax, blocked.shape, start, goal, legend={"ncol": 2, "fontsize": "small"})
    return ax


def panel_figure(
    frame: pd.DataFrame,
    plot: Callable[..., Axes] = plot_learning_curves,
    *,
    panels: Sequence[str] | None = None,
    panel_size: tuple[float, float] = (6.0, 4.5),
    stacked: bool = False,
    **kwargs: object,
) -> Figure:
    """One panel per map, titled "(a) NAME", "(b) NAME", ..., side by side (or `stacked`).

    The panels are the maps present in `frame`, in order of appearance (or `panels`); each is
    ``plot(frame[frame["map"] == name], ax=panel, **kwargs)``, e.g. `plot_learning_curves` on
    curves or `plot_convergence` on a summary. No panel is drawn for a map without rows.
    `panel_size` is one panel's (width, height) in inches.
    """
    names = list(dict.fromkeys(frame["map"])) if panels is None else list(panels)
    names = [name for name in names if (frame["map"] == name).any()]
    if not names:
        raise ValueError("nothing to draw: the frame has no rows")
    width, height = panel_size
    rows, columns = (len(names), 1) if stacked else (1, len(names))
    fig, axes = plt.subplots(
        rows, columns, figsize=(width * columns, height * rows), layout="constrained", squeeze=False
    )
    for letter, panel, name in zip(panel_letters(), axes.flat, names, strict=False):
        plot(frame[frame["map"] == name], ax=panel, **kwargs)
        panel.set_title(f"({letter}) {name}")
    return fig


def panel_letters() -> Iterator[str]:
    """a, b, ..., z, aa, ab, ...: a letter for any number of panels."""
    yield from ascii_lowercase
    for first in ascii_lowercase:
        for second in ascii_lowercase:
            yield first + second


def plot_heatmap(
    summary: pd.DataFrame,
    *,
    x: str,
    y: str,
    value: str = "median_convergence_episode",
    x_label: str | None = None,
    y_label: str | None = None,
    ax: Axes | None = None,
) -> Axes:
    """`value` of each configuration on a grid of two swept parameters, annotated.

    `summary` has one row per configuration (e.g. `rsrl.statistics.summaries.config_summary`) with
    columns `x`, `y` and `value`. An infinite value (half or more of the runs censored) is shown as
    "not conv." on a hatched cell; the colour scale covers the finite values.
    """
    ax = _axes(ax)
    grid = summary.pivot_table(index=y, columns=x, values=value, aggfunc="first")
    grid = grid.sort_index().sort_index(axis=1)
    values = grid.to_numpy(dtype=float)
    finite = np.where(np.isfinite(values), values, np.nan)
    image = ax.imshow(finite, origin="lower", cmap="viridis_r", aspect="auto")
    ax.figure.colorbar(image, ax=ax, label=value.replace("_", " "))
    low, high = np.nanmin(finite, initial=np.inf), np.nanmax(finite, initial=-np.inf)
    for (row, column), number in np.ndenumerate(values):
        text = "not conv." if np.isinf(number) else "–" if np.isnan(number) else f"{number:g}"
        dark = np.isfinite(number) and high > low and (number - low) / (high - low) > 0.6
        if np.isinf(number):
            ax.add_patch(
                plt.Rectangle((column - 0.5, row - 0.5), 1, 1, fill=False, hatch="//", lw=0)
            )
        colour = "white" if dark else "0.1"
        ax.text(column, row, text, ha="center", va="center", fontsize="small", color=colour)
    ax.set_xticks(range(grid.shape[1]), [_text(v) for v in grid.columns])
    ax.set_yticks(range(grid.shape[0]), [_text(v) for v in grid.index])
    ax.set_xlabel(x_label or x)
    ax.set_ylabel(y_label or y)
    return ax


def tick_label_overlaps(fig: Figure) -> list[tuple[str, str, str]]:
    """Tick labels of one axis whose drawn text extents overlap, as (axes title, first, second).

    The figure is drawn first, so the extents are those of the text as rendered (font, size,
    rotation, layout). Labels of ticks outside an axis's view are not drawn and not counted.
    """
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    found = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in _drawn_labels(axis)]
            for (first, a), (second, b) in itertools.combinations(boxes, 2):
                if _intersect(a, b):
                    found.append((ax.get_title(), first, second))
    return found


def _drawn_labels(axis: Axis) -> list[Text]:
    """The tick labels `axis` draws: visible, non-empty, at a tick inside the view."""
    low, high = sorted(axis.get_view_interval())
    slack = (high - low) * 1e-9
    return [
        tick.label1
        for tick in axis.get_major_ticks()
        if tick.label1.get_visible() and tick.label1.get_text()
        and low - slack <= tick.get_loc() <= high + slack
    ]  # fmt: skip


def _intersect(a: Bbox, b: Bbox, slack: float = 0.5) -> bool:
    """Whether two boxes (in pixels) share more than `slack` pixels each way."""
    return min(a.x1, b.x1) - max(a.x0, b.x0) > slack and min(a.y1, b.y1) - max(a.y0, b.y0) > slack


@contextmanager
def _at_dpi(fig: Figure, dpi: float | None) -> Iterator[None]:
    """Within: `fig` at `dpi` (its own when None), as `savefig` sets it while it draws."""
    own = fig.dpi
    fig.dpi = own if dpi is None else dpi
    try:
        yield
    finally:
        fig.dpi = own


def _label_boxes(fig: Figure, axes: Sequence[Axis], dpi: float | None) -> dict[Axis, list[Bbox]]:
    """The drawn extents of each axis's tick labels, in tick order, with `fig` laid out and its
    text measured at `dpi` (its own when None) without rasterizing: measured at the dpi it is
    saved at, a figure saved twice gives the same bytes."""
    with _at_dpi(fig, dpi):
        fig.draw_without_rendering()
        renderer = fig.canvas.get_renderer()
        return {axis: [t.get_window_extent(renderer) for t in _drawn_labels(axis)] for axis in axes}


def _spacing(boxes: Sequence[Bbox]) -> int:
    """The least k such that every k-th label is clear of the next kept one (1: all clear)."""
    for step in range(1, len(boxes) + 1):
        if not any(_intersect(boxes[i], boxes[i + step]) for i in range(len(boxes) - step)):
            return step
    return len(boxes)


def tidy_ticks(fig: Figure, dpi: float | None = None) -> Figure:
    """Make tick labels that overlap readable and return `fig`: x labels are turned 40°, then,
    like y labels, thinned to every k-th (from the first) so that no two kept ones overlap.

    The figure is laid out once to measure its text (twice when labels were turned), at `dpi`
    when given (that of the files it is saved to); axes whose labels are clear of each other
    are left as they are.
    """
    _tidy(fig, dpi)
    return fig


def _tidy(fig: Figure, dpi: float | None) -> bool:
    """`tidy_ticks`; whether it changed a label after its last measuring draw."""
    axes = [axis for ax in fig.axes for axis in (ax.xaxis, ax.yaxis)]
    boxes = _label_boxes(fig, axes, dpi)
    turned = [axis for axis in axes if axis.axis_name == "x" and _spacing(boxes[axis]) > 1]
    for axis in turned:
        _turn(axis)
    if turned:
        boxes = _label_boxes(fig, axes, dpi)
    thinned = False
    for axis, drawn in boxes.items():
        step = _spacing(drawn)
        if step > 1:
            thinned = True
            labels = _drawn_labels(axis)
            axis.set_ticks(
                [text.get_position()[axis.axis_name == "y"] for text in labels],
                [text.get_text() if i % step == 0 else "" for i, text in enumerate(labels)],
            )
            if axis in turned:
                _turn(axis)
    return thinned


_SETTLED: WeakKeyDictionary[Figure, tuple[tuple[float, float], bool, Bbox | None]] = (
    WeakKeyDictionary()
)
"""Figures `settle` has laid out: their size then, whether cropped, and the crop."""


def settle(fig: Figure, dpi: float | None = None, *, tight: bool = True) -> Bbox | None:
    """Tidy `fig`'s tick labels (`tidy_ticks`, at `dpi`), fix its axes where its layout engine
    puts them, and return the area a save shows: with `tight`, what is drawn plus
    :rc:`savefig.pad_inches` (in inches, as ``bbox_inches="tight"`` finds it); else None.

    Each later save or display then draws the figure once, where ``bbox_inches="tight"`` and a
    layout engine each draw it once more first; a figure settled before at the same size is
    left as it is. Its layout is kept from then on: resize it and settle it again.
    """
    size = tuple(fig.get_size_inches())
    known = _SETTLED.get(fig)
    if known is not None and known[:2] == (size, tight):
        return known[2]
    changed = _tidy(fig, dpi)
    area = None
    with _at_dpi(fig, dpi):
        if changed:  # lay it out again with its thinned labels
            fig.draw_without_rendering()
        if tight:
            area = fig.get_tightbbox(fig.canvas.get_renderer())
    if area is not None:
        pad = mpl.rcParams["savefig.pad_inches"]
        engine = fig.get_layout_engine()
        if pad == "layout" and isinstance(engine, ConstrainedLayoutEngine):
            area = area.padded(engine.get()["w_pad"], engine.get()["h_pad"])
        else:
            area = area.padded(0.0 if pad == "layout" else pad)
    with mpl.rc_context({"figure.autolayout": False, "figure.constrained_layout.use": False}):
        fig.set_layout_engine(None)
    _SETTLED[fig] = (size, tight, area)
    return area


def png_bytes(fig: Figure, dpi: float | None = None) -> bytes:
    """`fig` as PNG at `dpi` (its own when None), cropped as `settle` finds it: what a
    notebook shows of it, drawn once."""
    buffer = io.BytesIO()
    area = settle(fig, dpi)
    fig.savefig(buffer, format="png", dpi=fig.dpi if dpi is None else dpi, bbox_inches=area)
    return buffer.getvalue()


def _turn(axis: Axis) -> None:
    """Turn `axis`'s tick labels 40°, anchored at their right end under the tick."""
    for text in axis.get_majorticklabels():
        text.set(rotation=40, horizontalalignment="right", rotation_mode="anchor")


def save_figure(
    fig: Figure,
    directory: Path | str,
    stem: str,
    *,
    width: str | float | None = None,
    source: str | None = None,
) -> tuple[Path, ...]:
    """Write `fig` as `directory/stem`.png, .svg and .pdf; return the paths in that order.

    Saved in the journal style's settings (`rsrl.publish.style`: TrueType fonts in PDF, text as text
    in SVG). With `width` (``"column"``, ``"page"`` or inches) the figure is resized to it, aspect
    kept, and the page is exactly that wide; without, the page is cropped to what is drawn. Tick
    labels that would overlap at that size are turned or thinned, and the layout is then kept
    (`settle`), so that each format is one draw. `source`
    (the data the figure shows) goes into each file's metadata. Output is deterministic (no dates, a
    fixed SVG id salt) and each file is written atomically with mode 0644, so an interrupted save
    never leaves a partial figure.
    """
    if width is not None:
        inches, height = fig.get_size_inches()
        fig.set_size_inches(style.figure_size(width, height / inches))
        if fig.get_layout_engine() is None:
            fig.set_layout_engine("constrained")
    area = settle(fig, dpi=PNG_DPI, tight=width is None)
    job = FigureJob(fig, Path(directory), stem, area, style.SAVE_RC, save_metadata(source))
    return write_files(job)


def save_metadata(source: str | None = None) -> dict[str, dict[str, Any]]:
    """Per format, what a saved figure file records: the journal style's fields, and `source`
    (the data the figure shows) when given."""
    metadata = {fmt: dict(style.SAVE_METADATA[fmt]) for fmt in FIGURE_FORMATS}
    if source:
        for fmt, fields in metadata.items():
            fields[_SOURCE_KEY[fmt]] = source
    return metadata
