"""Figures of any sweep assembled from analysis frames: a panel per map, legends from the swept
parameters' symbols, captions.

The notebooks call these; each returns a figure or text and never reads or runs anything.
Panels and legends come from the data: any number of maps, any swept parameter or two.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.figure import Figure
from pandas.io.formats.style import Styler

from rsrl.files import atomic_write
from rsrl.model.config import PARAMETERS
from rsrl.model.grid import Grid, shortest_path
from rsrl.publish import plots, style
from rsrl.statistics import claims, inference, summaries


def swept(frame: pd.DataFrame) -> list[str]:
    """The parameters that vary between the configurations of `frame`, within any map."""
    names: dict[str, None] = {}
    for _, group in frame.drop_duplicates("config_id").groupby("map", sort=False):
        names.update(dict.fromkeys(summaries.swept_parameters(group)))
    return list(names)


def labels(frame: pd.DataFrame, parameters: Sequence[str] | None = None) -> dict[str, str]:
    """Legend text per config_id from its swept values: ``α = 0.4``, ``RSRL``, ``α = 0.4, ε = 0.1``.

    `parameters` defaults to those that vary in `frame` (`swept`); with none, the config_id.
    """
    parameters = swept(frame) if parameters is None else list(parameters)
    configs = frame.drop_duplicates("config_id")
    if not parameters:
        return {c: c for c in configs["config_id"]}
    return {
        row["config_id"]: ", ".join(PARAMETERS[p].label(row[p]) for p in parameters)
        for _, row in configs.iterrows()
    }


def learning_figure(
    curves: pd.DataFrame, parameters: Sequence[str] | None = None, x: str = "learn_episode"
) -> Figure:
    """A panel per map: mean return with 95 % CI bands and the optimal return, a line per curve."""
    return plots.panel_figure(
        curves, plots.plot_learning_curves, label=labels(curves, parameters), x=x
    )


def convergence_figure(
    summary: pd.DataFrame,
    parameters: Sequence[str] | None = None,
    endpoint: str = "near-optimal",
) -> Figure:
    """A panel per map: the median `endpoint` episode of each curve with its 95 % CI."""
    chosen = endpoint_summary(summary, endpoint)
    fig = plots.panel_figure(
        chosen, plots.plot_convergence, label=labels(chosen, parameters), panel_size=(6.0, 4.0)
    )
    if endpoint != "near-optimal":
        for ax in fig.axes:
            ax.set_ylabel(f"{endpoint} episode (median, 95% CI)")
    return fig


_SETTLING_COLUMNS = {
    "median_settling_episode": "median_convergence_episode",
    "settling_ci_low": "ci_low",
    "settling_ci_high": "ci_high",
}


def endpoint_summary(summary: pd.DataFrame, endpoint: str) -> pd.DataFrame:
    """`summary` with the `endpoint`'s median and CI in the columns the convergence plots read."""
    if endpoint == "near-optimal":
        return summary
    chosen = summary.drop(columns=list(_SETTLING_COLUMNS.values()))
    return chosen.rename(columns=_SETTLING_COLUMNS)


def survival_frame(runs: pd.DataFrame, endpoint: str = "near-optimal") -> pd.DataFrame:
    """Kaplan–Meier curves of `endpoint` per configuration of a run table, for `plot_survival`.

    Times are learning episodes; a censored run is censored at the last episode a window can
    start. Columns: the configuration columns of `runs`, time, survival.
    """
    parts = []
    for _, group in runs.groupby("config_id", sort=False):
        times, censored = claims.survival_times(group, endpoint, claims.COUNTS[0])
        curve = inference.kaplan_meier(times, censored)[["time", "survival"]]
        curve = pd.concat([pd.DataFrame({"time": [0.0], "survival": [1.0]}), curve])
        head = group.iloc[[0] * len(curve)][summaries.config_columns(group)]
        parts.append(pd.concat([head.reset_index(drop=True), curve.reset_index(drop=True)], axis=1))
    return pd.concat(parts, ignore_index=True)


def survival_figure(runs: pd.DataFrame, endpoint: str = "near-optimal") -> Figure:
    """A panel per map: Kaplan–Meier curves of `endpoint`, a line per configuration."""
    frame = survival_frame(runs, endpoint)
    return plots.panel_figure(frame, plots.plot_survival, label=labels(frame))


def sensitivity_figure(sensitivity: pd.DataFrame) -> Figure:
    """Each claim row's verdict (rows) at each convergence tolerance (columns)."""
    columns = [c for c in sensitivity.columns if c.startswith("tolerance")]
    height = 1.0 + 0.22 * len(sensitivity)
    fig, ax = plt.subplots(figsize=(9.0, height), layout="constrained")
    plots.plot_verdicts(sensitivity, rows=["claim", "map", "endpoint", "count"], columns=columns,
                        ax=ax)  # fmt: skip
    ax.set_xlabel("convergence tolerance (a window's episodes within ⌈tolerance·reference⌉ steps)")
    return fig


def difference_figure(differences: Mapping[str, pd.DataFrame], unit: str) -> Figure:
    """A histogram per comparison of its per-map differences (`comparisons.per_map_differences`).

    Negative: the first configuration reaches the endpoint sooner on that map.
    """
    fig, axes = plt.subplots(
        1, len(differences), figsize=(4.0 * len(differences), 3.4), layout="constrained",
        squeeze=False,
    )  # fmt: skip
    for ax, (name, frame) in zip(axes[0], differences.items(), strict=True):
        ax.hist(frame["difference"], bins=20, color="#0072b2", alpha=0.8)
        ax.axvline(0, color="0.3", linestyle="--", linewidth=1)
        ax.set_title(name, fontsize="medium")
        ax.set_xlabel(f"restricted mean difference ({unit})")
        ax.set_ylabel("maps")
    return fig


def heatmap_figure(
    summary: pd.DataFrame, x: str, y: str, value: str = "median_convergence_episode"
) -> Figure:
    """A panel per map: `value` over the grid of two swept parameters `x` and `y`."""
    return plots.panel_figure(
        summary, plots.plot_heatmap, x=x, y=y, value=value, panel_size=(6.0, 4.5),
        x_label=PARAMETERS[x].symbol, y_label=PARAMETERS[y].symbol,
    )  # fmt: skip


def map_figure(
    grids: Sequence[Grid], paths: Sequence[dict] | None = None, *, width: str | None = None
) -> Figure:
    """Each map with start, goal and the given paths (Fig. 1), titled "(a) NAME: L* = n".

    Without `width`: sized for a page on screen, side by side, a legend of the paths under each
    map. With a journal `width` (`rsrl.publish.style`: ``column`` stacks the maps, ``page``
    sets them side by side), as the bundle draws them.
    """
    if width is None:
        fig, axes = plt.subplots(1, len(grids), figsize=(11.0, 6.5), squeeze=False)
    else:
        inches, _ = style.figure_size(width)
        rows, columns = (len(grids), 1) if width == "column" else (1, len(grids))
        side = inches / columns
        fig, axes = plt.subplots(
            rows,
            columns,
            squeeze=False,
            layout="constrained",
            figsize=(inches, (side + 0.5) * rows),
        )
    drawn_paths = list(paths) if paths is not None else [None] * len(grids)
    for letter, ax, grid, drawn in zip(
        plots.panel_letters(), axes.flat, grids, drawn_paths, strict=False
    ):
        plots.plot_map(grid.obstacles, grid.start, grid.goal, drawn, ax=ax)
        if width is None:
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize="small")
        ax.set_title(f"({letter}) {grid.name}: L* = {grid.shortest_path}")
    if width is None:
        fig.subplots_adjust(bottom=0.22, wspace=0.25)
    return fig


def curve_caption(summary: pd.DataFrame, title: str) -> str:
    """A caption: what is drawn, how many runs and episodes, and where the CI comes from."""
    runs = int(summary["runs"].max())
    episodes = int(summary["learn_episodes"].max())
    return (
        f"**{title}.** Mean return per learning episode over {runs} runs per curve "
        f"({episodes} learning episodes after the shallow trials), with the 95 % percentile-"
        "bootstrap confidence band over runs; the dashed line is the optimal return "
        f"R_goal + (L* − 1)·R_learning-step. {panel_names(summary)}."
    )


def panel_names(frame: pd.DataFrame) -> str:
    """``Panel (a) map_a, (b) map_b``: the panels of a figure of `frame`, in drawing order."""
    names = list(dict.fromkeys(frame["map"]))
    letters = plots.panel_letters()
    listed = ", ".join(f"({next(letters)}) {name}" for name in names)
    return f"Panel{'s' if len(names) > 1 else ''} {listed}"


def show(fig: Figure) -> None:
    """Display `fig` now (so text after it follows it) and close it."""
    from IPython.display import display

    display(fig)
    plt.close(fig)


def table_view(table: pd.DataFrame, drop: Sequence[str] = ("experiment", "config_id")) -> Styler:
    """A table for reading: without the row index and the id columns, numbers to 3 decimals."""
    shown = table.drop(columns=list(drop), errors="ignore")
    return shown.style.hide(axis="index").format(
        precision=3, thousands=",", na_rep="–", escape="html"
    )  # a user's names are text, not markup


def comparison_view(comparison: pd.DataFrame) -> Styler:
    """`summaries.method_comparison` for reading: map, metric, pairs, censored, estimate, CI."""
    return table_view(comparison, drop=("experiment", "treatment", "control", "statistic"))


def save(fig: Figure, folder: str | Path | None, stem: str) -> None:
    """Save `fig` as PNG, SVG and PDF under `folder` when one is given; else write nothing."""
    if folder is not None:
        plots.save_figure(fig, folder, stem)


def draw_map(grid: Grid, out: Path) -> Path:
    """`out/<map>.png`: obstacles, start, goal and a shortest path (`rsrl maps --draw`)."""
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    plots.plot_map(
        grid.obstacles, grid.start, grid.goal, {"shortest path": shortest_path(grid)}, ax=ax
    )
    ax.set_title(f"{grid.name} (L* = {grid.shortest_path})")
    path = Path(out) / f"{grid.name}.png"
    atomic_write(
        path, lambda temporary: fig.savefig(temporary, format="png", dpi=120, bbox_inches="tight")
    )
    plt.close(fig)
    return path
