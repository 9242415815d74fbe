"""The paper's figures assembled from analysis frames: panels, captions and claim text.

The notebooks call these; each returns a figure or text and never reads or runs anything.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.figure import Figure
from pandas.io.formats.style import Styler

from rsrl import analysis, plots

SYMBOLS = {"alpha": "α", "epsilon": "ε", "ep_rule": "Ep_rule", "method": "method"}
METHOD_NAMES = {"rsrl": "RSRL", "qlearning": "Q-learning"}


def labels(frame: pd.DataFrame, parameter: str) -> dict[str, str]:
    """Legend text per config_id: ``α = 0.4``, or the method's name."""
    configs = frame.drop_duplicates("config_id")
    if parameter == "method":
        return {
            c: METHOD_NAMES.get(m, m)
            for c, m in zip(configs["config_id"], configs["method"], strict=True)
        }
    symbol = SYMBOLS.get(parameter, parameter)
    return {
        c: f"{symbol} = {v:g}"
        for c, v in zip(configs["config_id"], configs[parameter], strict=True)
    }


def learning_figure(curves: pd.DataFrame, parameter: str, x: str = "learn_episode") -> Figure:
    """Panels (a) map_a and (b) map_b: mean return with 95 % CI bands and the optimal return."""
    return plots.paper_figure(
        curves, plots.plot_learning_curves, label=labels(curves, parameter), x=x
    )


def convergence_figure(summary: pd.DataFrame, parameter: str) -> Figure:
    """Panels (a)/(b): the median convergence episode of each curve with its 95 % CI."""
    return plots.paper_figure(
        summary, plots.plot_convergence, label=labels(summary, parameter), figsize=(12.0, 4.0)
    )


def map_figure(grids: Sequence, paths: Sequence[dict]) -> Figure:
    """Fig. 1: each map with start, goal and the given paths, side by side."""
    fig, axes = plt.subplots(1, len(grids), figsize=(11.0, 6.5), squeeze=False)
    for letter, ax, grid, drawn in zip("abcdefgh", axes[0], grids, paths, strict=False):
        plots.plot_map(grid.obstacles, grid.start, grid.goal, drawn, ax=ax)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=2, fontsize="small")
        ax.set_title(f"({letter}) {grid.name}: L* = {grid.shortest_path}")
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
        "R_goal + (L* − 1)·R_learning-step. Panel (a) map_a, (b) map_b."
    )


def claims_markdown(claims: Sequence[analysis.Claim]) -> str:
    """Claims as Markdown: verdict in bold, then the criterion and the evidence."""
    return "\n\n".join(
        f"**{c.claim} on {c.map}: {c.verdict}.** Criterion: {c.criterion} Evidence: {c.evidence}"
        for c in claims
    )


def show(fig: Figure) -> None:
    """Display `fig` now (so text after it follows it) and close it."""
    from IPython.display import display

    display(fig)
    plt.close(fig)


def table_view(table: pd.DataFrame, drop: Sequence[str] = ("experiment", "config_id")) -> Styler:
    """A table for reading: without the row index and the id columns, numbers to 3 decimals."""
    shown = table.drop(columns=list(drop), errors="ignore")
    return shown.style.hide(axis="index").format(precision=3, thousands=",", na_rep="–")


def comparison_view(comparison: pd.DataFrame) -> Styler:
    """`analysis.method_comparison` for reading: map, metric, pairs, censored, estimate, CI."""
    return table_view(comparison, drop=("experiment", "treatment", "control", "statistic"))
