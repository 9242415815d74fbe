"""The paper's Table I as the runs used it, and the measured outcome per map and method."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd

from rsrl.model.config import PARAMETERS
from rsrl.publish.bundle import DataFile, Table
from rsrl.statistics import inference, summaries

TABLE_I_ROWS = {
    name: PARAMETERS[name].symbol
    for name in ("alpha", "epsilon", "gamma", "ep_rule", "r_goal", "r_rule_step", "r_learn_step")
}
"""The paper's Table I: its parameters, by their symbols."""


def parameter_table(metadata: dict) -> pd.DataFrame:
    """Table I from a results file's metadata: the RSRL configuration of each map, as text."""
    columns = {
        config["map"]: [f"{config[name]:g}" for name in TABLE_I_ROWS]
        for config in metadata["configurations"].values()
        if config["method"] == "rsrl"
    }
    return pd.DataFrame(columns, index=pd.Index(list(TABLE_I_ROWS.values()), name="parameter"))


def outcome_table(
    episodes: pd.DataFrame, runs: pd.DataFrame, n_boot: int = inference.N_BOOTSTRAP, seed: int = 0
) -> pd.DataFrame:
    """Per map and method: convergence, final return, final path length against L*, cost."""
    summary = summaries.config_summary(runs, n_boot=n_boot, seed=seed)
    learning = episodes[episodes["phase"] == "learn"]
    last = learning[learning["episode"] > learning.groupby("config_id")["episode"].transform("max")
                    - summaries.FINAL_EPISODES]  # fmt: skip
    final_steps = last.groupby("config_id")["steps"].mean()
    steps_per_run = (
        episodes.groupby(["config_id", "seed"])["steps"].sum().groupby("config_id").mean()
    )
    table = summary.assign(
        final_steps=summary["config_id"].map(final_steps),
        mean_total_steps=summary["config_id"].map(steps_per_run),
        shortest_path=summary["config_id"].map(
            episodes.groupby("config_id")["shortest_path"].first()
        ),
    )
    columns = {
        "map": "map", "method": "method", "runs": "runs",
        "converged_fraction": "converged fraction",
        "median_convergence_episode": "median convergence episode",
        "ci_low": "CI low", "ci_high": "CI high",
        "final_return": f"mean return, last {summaries.FINAL_EPISODES}",
        "optimal_return": "optimal return",
        "final_steps": f"mean steps, last {summaries.FINAL_EPISODES}",
        "shortest_path": "L*",
        "mean_total_steps": "env steps per run (incl. shallow trials)",
        "settled_fraction": "settled fraction",
        "median_settling_episode": "median settling episode",
        "median_route_excess": "final route: median excess over L*",
        "optimal_route_fraction": "final route: share of runs on a shortest path",
    }  # fmt: skip
    columns = {key: name for key, name in columns.items() if key in table}
    return table[list(columns)].rename(columns=columns).round(3)


TYPESET_OUTCOMES = (
    "map", "method", "converged fraction", "median convergence episode", "CI low", "CI high",
    "median settling episode", f"mean return, last {summaries.FINAL_EPISODES}",
    "env steps per run (incl. shallow trials)",
)  # fmt: skip
"""The outcomes a reader of the paper's Table I needs in its LaTeX (the CSV has them all)."""
TABLE_I_EXPERIMENT = "fig5"
"""The experiment run at Table I's parameters with both methods (the paper's Fig. 5)."""


def bundle_tables(
    files: Sequence[DataFile], frames: Mapping[str, pd.DataFrame], *, n_boot: int, seed: int
) -> dict[str, Table]:
    """Table I and the outcomes at its parameters, for a bundle that holds Fig. 5's data."""
    for file in files:
        if file.name != TABLE_I_EXPERIMENT:
            continue
        parameters = parameter_table(dict(file.metadata)).reset_index()
        own = frames[TABLE_I_EXPERIMENT]
        outcomes = outcome_table(own, summaries.run_convergence(own), n_boot=n_boot, seed=seed)
        return {
            "table1": Table(parameters, "Table I: parameters of the runs", (file,), parameters),
            "table1_outcomes": Table(
                outcomes,
                "Outcomes at Table I's parameters, per map and method",
                (file,),
                outcomes[[c for c in TYPESET_OUTCOMES if c in outcomes.columns]],
            ),
        }
    return {}
