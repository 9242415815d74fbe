"""The paper's reports: Fig. 1 and Table I (notebooks of their own) and Figs. 2–5 (the generic
sweep notebook on the paper's experiments), in the order the index lists them."""

from __future__ import annotations

from pathlib import Path

from rsrl.publish.study import Report, sweep_report

NOTEBOOKS = Path(__file__).resolve().parent / "notebooks"
"""The paper's own notebooks, shipped in its package (package data)."""

PAPER_EXPERIMENTS = ("fig2", "fig3", "fig4", "fig5")
"""The experiments of the paper's registry, whose tables its claims and Table I read."""
BEYOND_EXPERIMENTS = ("c4grid", "baselines", "rules", "heat", "families", "family_rules")
"""The experiments of `beyond.toml`, the study that goes past the paper."""

PAPER_REPORTS: dict[str, Report] = {
    "fig1_maps": Report(
        "fig1_maps", "Fig. 1: the two maps", NOTEBOOKS / "fig1_maps.ipynb", ("fig5",)
    ),
    "table1": Report(
        "table1", "Table I: parameters and outcomes", NOTEBOOKS / "table1.ipynb", ("fig5",)
    ),
    "fig2_learning_rate": sweep_report("fig2", "Fig. 2: learning rate", "fig2_learning_rate"),
    "fig3_exploration": sweep_report("fig3", "Fig. 3: exploration rate", "fig3_exploration"),
    "fig4_rule_episodes": sweep_report(
        "fig4", "Fig. 4: shallow-trial episodes", "fig4_rule_episodes"
    ),
    "fig5_rsrl_vs_qlearning": sweep_report(
        "fig5", "Fig. 5: RSRL vs Q-learning", "fig5_rsrl_vs_qlearning"
    ),
    "beyond": Report(
        "beyond",
        "Beyond the paper: does RSRL's advantage hold?",
        NOTEBOOKS / "beyond.ipynb",
        (*PAPER_EXPERIMENTS, *BEYOND_EXPERIMENTS),
    ),
}
