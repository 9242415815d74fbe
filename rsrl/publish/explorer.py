"""The explorer of `notebooks/explore.ipynb`: widgets for a map, a method, rules and learner
parameters, and what a few runs of them do, drawn within about a second.

A map is a bundled one or one typed into the text box (the map file format: ``.`` free, ``#``
obstacle, ``S`` start, ``G`` goal, top row first). On Run, `Explorer` computes the runs in
memory (`rsrl.execution.trace.sample_runs`: nothing cached or written), then draws the mean
learning curves, the Kaplan–Meier curves of both endpoints, and one run on the map: its
shallow trials' visits, the last trial and the final greedy route (`figures.run_figure`). What
it drew last stays in `Explorer.last`, so code (a test, or the next cell) can read it. Needs
``ipywidgets`` (the ``notebooks`` extra).
"""

from __future__ import annotations

import html
from collections.abc import Callable
from dataclasses import dataclass

import ipywidgets as widgets
import pandas as pd
from IPython.display import display
from matplotlib.figure import Figure

from rsrl.execution.trace import RunTrace, sample_runs, trace_run
from rsrl.limits import InputError
from rsrl.model.config import LEARNERS, METHODS, RULE_PHASE_METHODS, LearnerConfig
from rsrl.model.grid import BUNDLED_MAPS, MAPS_FOLDER, Grid, MapError, parse_map
from rsrl.model.learner import run_generator
from rsrl.model.rules import BUILTIN_RULES
from rsrl.publish import figures
from rsrl.statistics import endpoints, summaries

TYPED = "(the map typed below)"
"""The map choice that reads the text box."""
N_BOOT = 200
"""Bootstrap replicates of the curves' bands: enough for a picture, quick to draw."""


@dataclass(frozen=True)
class Exploration:
    """One press of Run: the configuration, its episode and run tables, the traced run and the
    figures drawn from them."""

    grid: Grid
    config: LearnerConfig
    episodes: pd.DataFrame
    runs: pd.DataFrame
    trace: RunTrace
    figures: dict[str, Figure]


def _map_text(name: str) -> str:
    return MAPS_FOLDER.joinpath(f"{name}.txt").read_text(encoding="utf-8")


class Explorer:
    """The widgets and what pressing Run does; `widget` is what a notebook displays.

    `bases` gives a map's base parameters (a study's `base_config`); the sliders start there
    when a bundled map is chosen.
    """

    def __init__(
        self,
        bases: Callable[[str, str], LearnerConfig],
        *,
        seeds: int = 20,
        episodes: int = 300,
        root_seed: int = 0,
        n_boot: int = N_BOOT,
    ) -> None:
        self.bases = bases
        self.n_boot = n_boot
        self.last: Exploration | None = None
        style = {"description_width": "8rem"}
        self.map = widgets.Dropdown(options=[*BUNDLED_MAPS, TYPED], value=BUNDLED_MAPS[0],
                                    description="map", style=style)  # fmt: skip
        self.text = widgets.Textarea(
            value=_map_text(BUNDLED_MAPS[0]), rows=12, layout=widgets.Layout(width="24rem")
        )
        self.method = widgets.Dropdown(options=METHODS, value="rsrl", description="method",
                                       style=style)  # fmt: skip
        self.rules = widgets.Dropdown(options=list(BUILTIN_RULES), value="paper",
                                      description="rules", style=style)  # fmt: skip
        self.learner = widgets.Dropdown(options=LEARNERS, value="q-learning",
                                        description="learner", style=style)  # fmt: skip
        self.alpha = widgets.FloatSlider(min=0.01, max=1.0, step=0.01, description="α",
                                         style=style)  # fmt: skip
        self.epsilon = widgets.FloatSlider(min=0.0, max=0.5, step=0.01, description="ε",
                                           style=style)  # fmt: skip
        self.gamma = widgets.FloatSlider(min=0.5, max=1.0, step=0.01, description="γ",
                                         style=style)  # fmt: skip
        self.ep_rule = widgets.IntSlider(min=0, max=300, description="Ep_rule", style=style)
        self.seeds = widgets.IntSlider(value=seeds, min=1, max=100, description="runs",
                                       style=style)  # fmt: skip
        self.episodes = widgets.IntSlider(value=episodes, min=endpoints.WINDOW, max=1000,
                                          description="learning episodes", style=style)  # fmt: skip
        self.root_seed = widgets.IntText(value=root_seed, description="root seed", style=style)
        self.run_index = widgets.IntText(value=0, description="run drawn", style=style)
        self.button = widgets.Button(description="Run", button_style="primary")
        self.message = widgets.HTML()
        self.output = widgets.Output()
        self.map.observe(self._chose_map, names="value")
        self.text.observe(self._typed, names="value")
        self.button.on_click(self.run)
        self._set_bases(BUNDLED_MAPS[0])

    def _set_bases(self, name: str) -> None:
        base = self.bases(name, self.method.value)
        self.alpha.value, self.epsilon.value, self.gamma.value = (
            base.alpha,
            base.epsilon,
            base.gamma,
        )
        self.ep_rule.value = base.ep_rule if self.method.value in RULE_PHASE_METHODS else 0

    def _chose_map(self, change: dict) -> None:
        if change["new"] != TYPED:
            self.text.value = _map_text(change["new"])
            self._set_bases(change["new"])

    def _typed(self, change: dict) -> None:
        if self.map.value != TYPED and change["new"] != _map_text(self.map.value):
            self.map.value = TYPED

    @property
    def widget(self) -> widgets.Widget:
        """The explorer as one widget: the choices on the left, the map's text on the right,
        then Run, a line for messages and the figures."""
        choices = widgets.VBox([
            self.map, self.method, self.rules, self.learner, self.alpha, self.epsilon,
            self.gamma, self.ep_rule, self.seeds, self.episodes, self.root_seed, self.run_index,
        ])  # fmt: skip
        return widgets.VBox(
            [widgets.HBox([choices, self.text]), self.button, self.message, self.output]
        )

    def config(self) -> LearnerConfig:
        """The configuration the widgets describe, validated (an `InputError` names the field)."""
        method = self.method.value
        name = self.map.value if self.map.value != TYPED else "typed"
        base = self.bases(name, method)
        return base.with_changes(
            alpha=self.alpha.value, epsilon=self.epsilon.value, gamma=self.gamma.value,
            ep_rule=self.ep_rule.value if method in RULE_PHASE_METHODS else 0,
            rules=self.rules.value, learner=self.learner.value,
        )  # fmt: skip

    def run(self, _button: widgets.Button | None = None) -> Exploration | None:
        """Compute and draw what the widgets describe; a bad map or value is said in one line
        (and nothing is drawn)."""
        name = self.map.value if self.map.value != TYPED else "typed"
        try:
            grid = parse_map(self.text.value, source="the map box", name=name)
            config = self.config()
        except (MapError, InputError, ValueError) as error:
            self.message.value = f"<b>Not run:</b> {html.escape(str(error))}"
            return None
        episodes = sample_runs(grid, config, self.seeds.value, self.episodes.value,
                               self.root_seed.value)  # fmt: skip
        runs = summaries.run_convergence(episodes)
        curves = summaries.learning_curves(episodes, n_boot=self.n_boot, seed=0)
        run = min(max(self.run_index.value, 0), self.seeds.value - 1)
        trace = trace_run(grid, config, self.episodes.value,
                          run_generator(self.root_seed.value, run))  # fmt: skip
        drawn = {
            "learning": figures.learning_figure(curves),
            **{f"survival {e}": figures.survival_figure(runs, e) for e in figures.REACHED_COLUMNS},
            "run": figures.run_figure([trace], [f"{grid.name}, run {run}"]),
        }
        reached = runs["converged"].mean()
        self.message.value = (
            f"{self.seeds.value} runs × {self.episodes.value} learning episodes on {grid.name} "
            f"(L* = {grid.shortest_path}): {reached:.0%} of the runs reach the near-optimal "
            "endpoint."
        )
        with self.output:
            self.output.clear_output(wait=True)
            for fig in drawn.values():
                figures.show(fig)
        self.last = Exploration(grid, config, episodes, runs, trace, drawn)
        return self.last

    def show(self) -> None:
        """Display the explorer and draw its first picture."""
        display(self.widget)
        self.run()
