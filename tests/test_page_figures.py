"""The figures the pages draw stay readable: censored medians drawn as censored, axes from 0,
and no two tick labels of an axis overlapping once drawn (measured from the rendered text)."""

from __future__ import annotations

import inspect

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from rsrl.execution.registry import select
from rsrl.execution.runner import Settings, run_experiments
from rsrl.execution.store import read_table
from rsrl.execution.trace import trace_run
from rsrl.model.grid import load_map, shortest_path
from rsrl.model.learner import run_generator
from rsrl.paper import STUDY
from rsrl.publish import figures, plots
from rsrl.statistics import claims, comparisons, summaries


@pytest.fixture(autouse=True)
def agg_backend():
    """Draw headless and close every figure a test made."""
    plt.switch_backend("Agg")
    yield
    plt.close("all")


def test_overlapping_labels_are_found_from_their_drawn_extents():
    fig, ax = plt.subplots(figsize=(2.0, 1.5))
    ax.set_xticks([0, 1, 2], ["a long label", "another long one", "c"])
    ax.set_yticks([0.0, 0.5, 1.0], ["0", "0.5", "1"])
    found = plots.tick_label_overlaps(fig)
    assert ("", "a long label", "another long one") in found
    assert all(pair[1:] != ("0", "0.5") for pair in found)  # y labels are far apart
    apart, ax = plt.subplots(figsize=(6.0, 1.5))
    ax.set_xticks([0, 1, 2], ["a", "b", "c"])
    assert plots.tick_label_overlaps(apart) == []


def test_tidy_ticks_turns_crowded_x_labels_thins_y_labels_and_leaves_the_rest():
    fig, (crowded, fine) = plt.subplots(1, 2, figsize=(4.0, 1.2))
    crowded.set_xticks(range(12), [f"method = long-{i}" for i in range(12)])
    crowded.set_yticks(range(0, 100, 5))
    crowded.set_ylim(0, 95)
    fine.set_xticks([0, 1], ["a", "b"])
    assert plots.tick_label_overlaps(fig)
    plots.tidy_ticks(fig)
    assert plots.tick_label_overlaps(fig) == []
    assert {t.get_rotation() for t in crowded.get_xticklabels()} == {40.0}
    shown = [t.get_text() for t in crowded.get_yticklabels() if t.get_text()]
    assert shown[0] == "0" and 1 < len(shown) < 20  # every k-th kept, from the first
    assert {t.get_rotation() for t in fine.get_xticklabels()} == {0.0}
    assert [t.get_text() for t in fine.get_xticklabels()] == ["a", "b"]


def censored_summary() -> pd.DataFrame:
    """Three configurations of 100 runs over 600 learning episodes: one converged, one whose
    CI is open above, one whose median is censored (4 of 100 reached)."""
    return pd.DataFrame(
        {
            "config_id": ["a", "b", "c"],
            "map": "map_b",
            "method": ["qlearning", "qlearning", "rsrl"],
            "runs": 100,
            "learn_episodes": 600,
            "converged_fraction": [1.0, 0.57, 0.04],
            "median_convergence_episode": [220.5, 587.5, np.inf],
            "ci_low": [215.0, 582.5, np.inf],
            "ci_high": [223.5, np.inf, np.inf],
        }
    )


def test_convergence_draws_censoring_as_censoring_from_zero():
    ax = plots.plot_convergence(censored_summary(), label="config_id")
    assert ax.get_ylim()[0] == 0 and ax.get_ylim()[1] > 600
    medians = [line for line in ax.lines if line.get_marker() in ("o", "^")]
    assert [(m.get_marker(), list(m.get_ydata())) for m in medians] == [
        ("o", [220.5]), ("o", [587.5]), ("^", [600.0]),
    ]  # fmt: skip
    assert medians[2].get_markerfacecolor() == "none"
    intervals = [line for line in ax.lines if line.get_marker() in ("None", "") and len(
        line.get_xdata()) == 2 and line.get_xdata()[0] == line.get_xdata()[1]]  # fmt: skip
    assert [(list(i.get_ydata()), i.get_linestyle()) for i in intervals] == [
        ([215.0, 223.5], "-"), ([582.5, 600.0], "--"),
    ]  # fmt: skip
    arrows = [a for a in ax.texts if a.arrow_patch is not None]
    assert sorted(a.xy[0] for a in arrows) == [1, 2]  # the open CI and the censored median
    assert all(a.xyann[1] == 600.0 and a.xy[1] > 600.0 for a in arrows)
    reached = sorted(t.get_text() for t in ax.texts if t.get_text())
    assert reached == ["100/100 reached", "4/100 reached", "57/100 reached"]
    (limit,) = [line for line in ax.lines if line.get_linestyle() == ":"]
    assert list(limit.get_ydata()) == [600.0, 600.0]
    assert ax.get_yticklabels()[-1].get_text() == "600 (end)"


def test_a_share_without_a_run_count_is_a_percentage_and_settling_reads_its_own_share():
    summary = censored_summary().drop(columns="runs")
    ax = plots.plot_convergence(summary)
    assert "4% reached" in [t.get_text() for t in ax.texts]
    both = censored_summary().assign(
        settled_fraction=1.0, median_settling_episode=278.0, settling_ci_low=270.0,
        settling_ci_high=290.0,
    )  # fmt: skip
    fig = figures.convergence_figure(both, endpoint="settling")
    assert sorted({t.get_text() for t in fig.axes[0].texts if t.get_text()}) == ["100/100 reached"]
    assert figures.mostly_censored(both) and not figures.mostly_censored(both, "settling")


@pytest.fixture(scope="module")
def tiny(tmp_path_factory) -> dict[str, pd.DataFrame]:
    """Episode tables of three experiments of the paper's study at 3 runs × 25 episodes: a
    method comparison, a one-parameter sweep and a two-parameter one."""
    data = tmp_path_factory.mktemp("data")
    settings = Settings(seeds=3, episodes=25, root_seed=0, jobs=1, out=data)
    run_experiments(select(STUDY.registry(), ["fig5", "fig2", "heat"]), settings)
    return {name: read_table(data / f"{name}.parquet") for name in ("fig5", "fig2", "heat")}


def page_figures(tiny: dict[str, pd.DataFrame]) -> dict[str, plt.Figure]:
    """Every figure function of `rsrl.publish.figures` on the tiny tables, as the pages call
    it: one endpoint or x axis per experiment, the crowded two-parameter sweep among them."""
    drawn = {}
    runs = {name: summaries.run_convergence(episodes) for name, episodes in tiny.items()}
    summary = {name: summaries.config_summary(r, n_boot=50) for name, r in runs.items()}
    for name, x, endpoint in (("fig5", "learn_episode", "near-optimal"),
                              ("fig2", "mean_cumulative_steps", "settling")):  # fmt: skip
        curves = summaries.learning_curves(tiny[name], n_boot=50)
        drawn[f"{name} learning"] = figures.learning_figure(curves, x=x)
        drawn[f"{name} {endpoint}"] = figures.convergence_figure(summary[name], endpoint=endpoint)
        drawn[f"{name} survival"] = figures.survival_figure(runs[name], endpoint)
    drawn["heat medians"] = figures.convergence_figure(summary["heat"])
    drawn["heatmap"] = figures.heatmap_figure(summary["heat"], x="alpha", y="ep_rule")
    decided = claims.claims_sensitivity(tiny["fig5"], STUDY.registry()["fig5"].claims, n_boot=50)
    drawn["sensitivity"] = figures.sensitivity_figure(decided)
    effects = comparisons.paired_effects(runs["fig5"], "method", "rsrl", "qlearning", by="learner",
                                     n_boot=20)  # fmt: skip
    drawn["effects"] = figures.effect_figure(effects, "learner", "RSRL − Q-learning")
    differences = comparisons.per_map_differences(runs["fig5"], "method", "rsrl", "qlearning")
    drawn["differences"] = figures.difference_figure({"rsrl − qlearning": differences}, "episodes")
    grids = [load_map("map_a"), load_map("map_b")]
    drawn["maps"] = figures.map_figure(grids, [{"shortest path": shortest_path(g)} for g in grids])
    drawn["maps, a column"] = figures.map_figure(grids, width="column")
    traces = [trace_run(g, STUDY.base_config(g.name), 10, run_generator(0, 0)) for g in grids]
    drawn["runs on the maps"] = figures.run_figure(traces)
    return drawn


FIGURE_FUNCTIONS = {
    "learning_figure", "convergence_figure", "survival_figure", "heatmap_figure",
    "sensitivity_figure", "difference_figure", "map_figure", "run_figure", "effect_figure",
}  # fmt: skip
"""The figure functions `page_figures` draws: every ``*_figure`` of `rsrl.publish.figures`."""


def test_page_figures_cover_every_figure_function():
    defined = {
        n for n, f in inspect.getmembers(figures, inspect.isfunction) if n.endswith("_figure")
    }
    assert defined == FIGURE_FUNCTIONS


def test_no_figure_a_page_draws_has_overlapping_tick_labels(tiny):
    for name, fig in page_figures(tiny).items():
        plots.tidy_ticks(fig)  # what `figures.show` and `plots.save_figure` do before drawing
        assert plots.tick_label_overlaps(fig) == [], name
        plt.close(fig)
