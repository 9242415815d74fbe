"""Figures of any sweep assembled from analysis frames: a panel per map, legends from the swept
parameters' symbols, captions.

The notebooks call these; each returns a figure or text and never reads or runs anything.
Panels and legends come from the data: any number of maps, any swept parameter or two.
"""

from __future__ import annotations

import html
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import pandas as pd
from matplotlib.figure import Figure

from rsrl.files import atomic_write
from rsrl.model.config import PARAMETERS
from rsrl.model.grid import Grid, shortest_path
from rsrl.publish import figure_files, plots, reading, style
from rsrl.statistics import claims, comparisons, endpoints, inference, summaries
from rsrl.statistics.endpoints import ENDPOINTS

if TYPE_CHECKING:
    from IPython.display import HTML

    from rsrl.execution.trace import RunTrace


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
    """A panel per map: the median `endpoint` episode of each curve with its 95 % CI.

    When two parameters vary and one of them is numeric, that one is the x axis and the other
    gets a line, a colour and a legend entry per value (`plots.plot_convergence_grid`).
    """
    chosen = endpoint_summary(summary, endpoint)
    names = swept(chosen) if parameters is None else list(parameters)
    numeric = [n for n in names if PARAMETERS[n].kind is not str]
    if len(names) == 2 and len(numeric) == 1:
        hue = next(n for n in names if n not in numeric)
        fig = plots.panel_figure(
            chosen, plots.plot_convergence_grid, x=numeric[0], hue=hue,
            names={v: PARAMETERS[hue].label(v) for v in chosen[hue].unique()},
            panel_size=(6.0, 4.0),
        )  # fmt: skip
        for ax in fig.axes:
            ax.set_xlabel(PARAMETERS[numeric[0]].symbol)
    else:
        fig = plots.panel_figure(
            chosen, plots.plot_convergence, label=labels(chosen, names), panel_size=(6.0, 4.0)
        )
    if endpoint != "near-optimal":
        for ax in fig.axes:
            ax.set_ylabel(f"{endpoint} episode (median, 95% CI)")
    if ENDPOINTS[endpoint].descriptive:
        fig.suptitle(f"{endpoint}: descriptive (its plateau depends on the run's last episodes)")
    return fig


_SETTLING_COLUMNS = {
    "settled_fraction": "converged_fraction",
    "median_settling_episode": "median_convergence_episode",
    "settling_ci_low": "ci_low",
    "settling_ci_high": "ci_high",
}


def endpoint_summary(summary: pd.DataFrame, endpoint: str) -> pd.DataFrame:
    """`summary` with the `endpoint`'s median and CI in the columns the convergence plots read."""
    if endpoint == "near-optimal":
        return summary
    chosen = summary.drop(columns=list(_SETTLING_COLUMNS.values()), errors="ignore")
    return chosen.rename(columns=_SETTLING_COLUMNS)


REACHED_COLUMNS = {"near-optimal": "converged_fraction", "settling": "settled_fraction"}
"""The column of a `config_summary` holding the share of runs that reached each endpoint."""


def mostly_censored(summary: pd.DataFrame, endpoint: str = "near-optimal") -> bool:
    """Whether half or more of the runs of some configuration never reached `endpoint`.

    Their median is then infinite and says little; the Kaplan–Meier curve is the picture to
    show first.
    """
    return bool((summary[REACHED_COLUMNS[endpoint]] <= 0.5).any())


def survival_frame(runs: pd.DataFrame, endpoint: str = "near-optimal") -> pd.DataFrame:
    """Kaplan–Meier curves of `endpoint` per configuration of a run table, for `plot_survival`.

    Times are learning episodes; a censored run is censored at the last episode a window can
    start. Columns: the configuration columns of `runs`, time, survival.
    """
    parts = []
    for _, group in runs.groupby("config_id", sort=False):
        times, censored = endpoints.survival_times(group, endpoint, endpoints.COUNTS[0])
        curve = inference.kaplan_meier(times, censored)[["time", "survival"]]
        curve = pd.concat([pd.DataFrame({"time": [0.0], "survival": [1.0]}), curve])
        head = group.iloc[[0] * len(curve)][summaries.config_columns(group)]
        parts.append(pd.concat([head.reset_index(drop=True), curve.reset_index(drop=True)], axis=1))
    return pd.concat(parts, ignore_index=True)


def survival_figure(runs: pd.DataFrame, endpoint: str = "near-optimal") -> Figure:
    """A panel per map: Kaplan–Meier curves of `endpoint`, a line per configuration."""
    frame = survival_frame(runs, endpoint)
    fig = plots.panel_figure(frame, plots.plot_survival, label=labels(frame))
    if ENDPOINTS[endpoint].descriptive:
        fig.suptitle(f"{endpoint}: descriptive (its plateau depends on the run's last episodes)")
    return fig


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

    Negative: the first configuration reaches the endpoint sooner on that map. Maps where the
    difference is not estimable (NaN) are left out of the histogram and counted in the title.
    """
    fig, axes = plt.subplots(
        1, len(differences), figsize=(4.0 * len(differences), 3.4), layout="constrained",
        squeeze=False,
    )  # fmt: skip
    for ax, (name, frame) in zip(axes[0], differences.items(), strict=True):
        estimated = frame["difference"].dropna()  # a map without events before its horizon
        if len(estimated):
            ax.hist(estimated, bins=20, color="#0072b2", alpha=0.8)
        ax.axvline(0, color="0.3", linestyle="--", linewidth=1)
        missing = len(frame) - len(estimated)
        note = f"\n({missing} of {len(frame)} maps not estimable)" if missing else ""
        ax.set_title(name + note, fontsize="medium")
        ax.set_xlabel(f"restricted mean difference ({unit})")
        ax.set_ylabel("maps")
    return fig


def effect_figure(effects: pd.DataFrame, by: str, what: str) -> Figure:
    """A panel per endpoint and count: each group's effect per value of `by`, with its CI.

    `effects` is a `comparisons.paired_effects` frame; `what` names the difference on the y
    axis (e.g. "RSRL − the same learner without rules"). Below zero: the first is faster.
    """
    endpoints = list(dict.fromkeys(effects["endpoint"]))
    counts = list(dict.fromkeys(effects["count"]))
    values = list(dict.fromkeys(effects[by]))
    groups = list(dict.fromkeys(effects["group"]))
    fig, axes = plt.subplots(
        len(endpoints), len(counts), figsize=(5.2 * len(counts), 3.6 * len(endpoints)),
        layout="constrained", squeeze=False,
    )  # fmt: skip
    colours = style.colours(len(values))
    width = 0.8 / len(values)
    letters = plots.panel_letters()
    for row, endpoint in enumerate(endpoints):
        for column, count in enumerate(counts):
            ax = axes[row][column]
            for index, (value, colour) in enumerate(zip(values, colours, strict=True)):
                chosen = (
                    effects[
                        (effects["endpoint"] == endpoint)
                        & (effects["count"] == count)
                        & (effects[by] == value)
                    ]
                    .set_index("group")
                    .reindex(groups)
                )
                x = [g + (index - (len(values) - 1) / 2) * width for g in range(len(groups))]
                below = chosen["estimate"] - chosen["ci_low"]
                above = chosen["ci_high"] - chosen["estimate"]
                ax.errorbar(
                    x, chosen["estimate"], yerr=[below, above], fmt="o", color=colour, capsize=3,
                    label=PARAMETERS[by].label(value),
                )  # fmt: skip
            ax.axhline(0, color="0.3", linestyle="--", linewidth=1)
            ax.set_xticks(range(len(groups)), groups)
            ax.set_title(f"({next(letters)}) {endpoint}, {count}", fontsize="medium")
            ax.set_ylabel(f"{what} ({'steps' if count == claims.COUNTS[2] else 'episodes'})")
    axes[0][-1].legend(fontsize="small", loc="best")
    missing = effects["estimate"].isna()
    if missing.any():
        fig.supxlabel(
            "no point: not estimable (no run of either arm reaches the endpoint before the "
            "horizon) for " + ", ".join(
                sorted({f"{PARAMETERS[by].label(r[by])} on {r['group']}"
                        for _, r in effects[missing].iterrows()})
            ),
            fontsize="small",
        )  # fmt: skip
    return fig


def tally_sentence(
    subject: str, rows: pd.DataFrame, group_of: Callable[[str], str | None] | None = None
) -> str:
    """One sentence: how many of `subject`'s claim rows gave each verdict, place by place.

    A place is a map, or a group of maps (`group_of`: map -> group, None for a map of its
    own); a test is one row (an endpoint and a count on one map). For example "SARSA: on map_a
    reproduced in 6 of 6 tests; on blocks40 (10 maps) reproduced in 50, inconclusive in 10 of
    60 tests."
    """
    places = rows["map"].map(lambda name: (group_of(name) if group_of else None) or name)
    parts = []
    for place, chosen in rows.groupby(places, sort=False):
        found = chosen["verdict"].value_counts()
        tally = ", ".join(
            f"{verdict} in {found[verdict]}" for verdict in comparisons.VERDICTS if verdict in found
        )
        maps = chosen.loc[chosen["map"] != place, "map"].nunique()  # not a family's own row
        where = f"{place} ({maps} maps)" if maps > 1 else str(place)
        parts.append(f"on {where} {tally} of {len(chosen)} tests")
    return f"{subject}: " + "; ".join(parts) + "."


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


def run_figure(traces: Sequence[RunTrace], titles: Sequence[str] | None = None) -> Figure:
    """A panel per traced run (`rsrl.execution.trace.trace_run`): its shallow trials' visits
    on the map, the last trial's path and the final greedy route, titled "(a) NAME, ..."."""
    titles = list(titles) if titles is not None else [t.grid.name for t in traces]
    fig, axes = plt.subplots(1, len(traces), figsize=(5.8 * len(traces), 6.2), squeeze=False,
                             layout="constrained")  # fmt: skip
    for letter, ax, trace, title in zip(plots.panel_letters(), axes[0], traces, titles,
                                        strict=False):  # fmt: skip
        grid = trace.grid
        plots.plot_run_on_map(grid.obstacles, grid.start, grid.goal, trace.visits, trace.route,
                              trace.paths[-1] if trace.paths else None, ax=ax)  # fmt: skip
        trials = f"{len(trace.paths)} shallow trials" if trace.paths else "no shallow trial"
        ax.set_title(f"({letter}) {title}: {trials}")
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


def claim_sentences(
    rows: pd.DataFrame,
    texts: Mapping[str, str],
    families: Mapping[str, str] | None = None,
    notes: Mapping[tuple[str, str], str] | None = None,
) -> list[str]:
    """One sentence per claim and map of decided claim rows: what held, under which endpoint,
    with the number that says it.

    The sentence reads the rows of the paper's count (learning episodes, else the first count
    a claim has); where another count gives another verdict, a clause says so. Rows on the
    maps of a family (`families`: map name -> family) make one sentence per claim and family:
    on how many of its maps each verdict held. Where the endpoints disagree, the sentence ends
    with the claim and map's note (`notes`: (claim, map) -> text, e.g. where the routes end).
    The tables keep the details.
    """
    families, notes = dict(families or {}), dict(notes or {})
    named = rows[~rows["map"].isin(list(families))]
    sentences = []
    for (claim, where), group in named.groupby(["claim", "map"], sort=False):
        sentence = _claim_sentence(claim, where, group, texts)
        if (claim, where) in notes and _base_rows(group)["verdict"].nunique() > 1:
            sentence = f"{sentence[:-1]}; {notes[claim, where]}."
        sentences.append(sentence)
    on_family = rows[rows["map"].isin(list(families))]
    on_family = on_family.assign(family=on_family["map"].map(families))
    for (claim, family), group in on_family.groupby(["claim", "family"], sort=False):
        base = _base_rows(group)
        parts = []
        for endpoint, chosen in base.groupby("endpoint", sort=False):
            tally = chosen["verdict"].value_counts()
            held = ", ".join(f"{v} on {tally[v]}" for v in reading.VERDICT_STYLE if v in tally)
            parts.append(f"{held} of {len(chosen)} maps under {endpoint}")
        sentences.append(
            f"**{claim} · {family}** ({texts.get(claim, claim)}){_in(base)}: "
            + "; ".join(parts)
            + "."
        )
    return sentences


def _base_rows(group: pd.DataFrame) -> pd.DataFrame:
    """The rows of a claim's first count: learning episodes when it has them."""
    counts = list(dict.fromkeys(group["count"]))
    base = claims.COUNTS[0] if claims.COUNTS[0] in counts else counts[0]
    return group[group["count"] == base]


def _claim_sentence(claim: str, where: str, group: pd.DataFrame, texts: Mapping[str, str]) -> str:
    base = _base_rows(group)
    held: dict[str, dict[str, list[str]]] = {}  # verdict -> the number -> endpoints
    for row in base.to_dict("records"):
        held.setdefault(row["verdict"], {}).setdefault(_the_number(row), []).append(row["endpoint"])
    said = "; ".join(
        f"{verdict} {_under(places)} ({number})"
        for verdict, numbers in held.items()
        for number, places in numbers.items()
    )
    otherwise: dict[tuple[str, str], list[str]] = {}  # (count, verdict) -> endpoints
    for row in group[group["count"] != base["count"].iloc[0]].to_dict("records"):
        same = base.loc[base["endpoint"] == row["endpoint"], "verdict"]
        if len(same) and row["verdict"] != same.iloc[0]:
            otherwise.setdefault((row["count"], row["verdict"]), []).append(row["endpoint"])
    tail = "".join(
        f"; in {count}, {verdict} {_under(places)}"
        for (count, verdict), places in otherwise.items()
    )
    return f"**{claim} · {where}** ({texts.get(claim, claim)}){_in(base)}: {said}{tail}."


def _under(places: Sequence[str]) -> str:
    """``under near-optimal and settling``; a measure that is no time, ``on mean-return``."""
    timed = all(e in claims.ENDPOINTS for e in places)
    return f"{'under' if timed else 'on'} {' and '.join(places)}"


def _in(base: pd.DataFrame) -> str:
    """``, in learning episodes``: the count a sentence reads (none for a per-run measure)."""
    count = base["count"].iloc[0]
    return f", in {count}" if count in claims.COUNTS else ""


def _the_number(row: Mapping[str, object]) -> str:
    """The number that says a row's verdict: paired wins or losses, medians, or the effect."""
    wins, losses, open_ = (row.get(k) for k in ("wins", "losses", "undecidable"))
    if pd.notna(wins) and pd.notna(losses):
        pairs = int(wins) + int(losses) + (int(open_) if pd.notna(open_) else 0)
        if row["verdict"] == claims.CONTRADICTED:
            return f"lost {int(losses)} of {pairs} pairs"
        if row["verdict"] == claims.REPRODUCED:
            return f"won {int(wins)} of {pairs} pairs"
        return f"won {int(wins)}, lost {int(losses)} of {pairs} pairs"
    evidence = str(row.get("evidence", ""))
    if evidence.startswith("median by value"):
        return f"median {row['count']} by value: {evidence.split('): ', 1)[-1]}"
    return str(row.get("effect", ""))


EVIDENCE_ANCHOR = "evidence-{experiment}"
"""The id of the place on a page where an experiment's claims are decided; the index links
each claim row there (`rsrl.publish.pages`)."""


def evidence_anchor(experiment: str) -> HTML:
    """An empty anchor with the id `EVIDENCE_ANCHOR` of `experiment`, for the index to link."""
    from IPython.display import HTML

    anchor = html.escape(EVIDENCE_ANCHOR.format(experiment=experiment), quote=True)
    return HTML(f'<a id="{anchor}"></a>')


def show(fig: Figure) -> None:
    """Display `fig` now (so text after it follows it), as a PNG at its own dpi cropped to what
    is drawn, and close it; tick labels that would overlap are turned or thinned first, unless
    `plots.save_figure` did so already (`plots.settle`)."""
    from IPython.display import Image, display

    display(Image(plots.png_bytes(fig), format="png"))
    plt.close(fig)


def save(fig: Figure, folder: str | Path | None, stem: str) -> None:
    """Save `fig` as PNG, SVG and PDF under `folder` when one is given; else write nothing.

    While a page is rendered, the files are written beside its kernel, which goes on at once
    (`rsrl.publish.figure_files`); the page is written once they are."""
    if folder is None:
        return
    jobs = figure_files.jobs_folder()
    if jobs is None:
        plots.save_figure(fig, folder, stem)
        return
    area = plots.settle(fig, dpi=figure_files.PNG_DPI)
    job = figure_files.FigureJob(
        fig, Path(folder), stem, area, style.SAVE_RC, plots.save_metadata()
    )
    figure_files.hand_over(job, jobs)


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
