"""Tests of rsrl.publish.plots: what is drawn is the data, and saved figures are reproducible."""

from __future__ import annotations

import io
import stat

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import PolyCollection

from rsrl.publish import plots, style
from rsrl.statistics import summaries


@pytest.fixture(autouse=True)
def agg_backend():
    """Draw headless and close every figure a test made."""
    plt.switch_backend("Agg")
    yield
    plt.close("all")


def curves_frame() -> pd.DataFrame:
    """Learning curves of two configurations on one map (L* = 10, optimal return 991)."""
    rows = []
    for config_id, alpha, level in (("a", 0.4, 900.0), ("b", 0.6, 950.0)):
        for episode in (1, 2, 3):
            mean = level + 10 * episode
            rows.append(
                {
                    "config_id": config_id,
                    "map": "map_a",
                    "alpha": alpha,
                    "shortest_path": 10,
                    "r_goal": 1000.0,
                    "r_learn_step": -1.0,
                    "learn_episode": episode,
                    "mean_return": mean,
                    "ci_low": mean - 5,
                    "ci_high": mean + 5,
                    "mean_cumulative_steps": 100.0 * episode,
                }
            )
    return pd.DataFrame(rows)


def test_the_palette_is_seaborns_colour_blind_palette():
    sns = pytest.importorskip("seaborn")
    for n in (1, 4, 10, 13, 25):
        assert style.colours(n) == list(sns.color_palette(style.PALETTE, n))
    cycle = style.journal_rc()["axes.prop_cycle"].by_key()["color"]
    assert cycle == list(sns.color_palette(style.PALETTE).as_hex())


def test_curves_are_the_group_means_with_their_bands():
    curves = curves_frame()
    ax = plots.plot_learning_curves(curves, label="alpha")
    solid = [line for line in ax.lines if line.get_linestyle() == "-"]
    assert [line.get_label() for line in solid] == ["0.4", "0.6"]
    for line, (_, curve) in zip(solid, curves.groupby("config_id"), strict=True):
        assert list(line.get_xdata()) == [1, 2, 3]
        assert list(line.get_ydata()) == list(curve.mean_return)
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    assert len(bands) == 2
    corners = {tuple(point) for point in bands[0].get_paths()[0].vertices}
    low = {(1.0, 905.0), (2.0, 915.0), (3.0, 925.0)}
    high = {(1.0, 915.0), (2.0, 925.0), (3.0, 935.0)}
    assert corners == low | high
    assert ax.get_legend().get_title().get_text() == "alpha"


def test_optimal_return_is_a_dashed_reference_line():
    ax = plots.plot_learning_curves(curves_frame())
    (reference,) = [line for line in ax.lines if line.get_linestyle() == "--"]
    assert list(reference.get_ydata()) == [991.0, 991.0]
    assert reference.get_label() == "optimal return"


def test_curves_against_environment_steps_and_mapped_labels():
    ax = plots.plot_learning_curves(
        curves_frame(), x="mean_cumulative_steps", label={"a": "slow", "b": "fast"}
    )
    assert list(ax.lines[0].get_xdata()) == [100.0, 200.0, 300.0]
    assert [t.get_text() for t in ax.get_legend().get_texts()][:2] == ["slow", "fast"]
    assert "environment steps" in ax.get_xlabel()


def test_given_axis_is_used_and_returned():
    fig, ax = plt.subplots()
    assert plots.plot_learning_curves(curves_frame(), ax=ax) is ax
    assert len(fig.axes) == 1


def summary_frame() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "config_id": ["a", "b"],
            "map": "map_a",
            "alpha": [0.4, 0.6],
            "learn_episodes": 600,
            "median_convergence_episode": [12.0, np.inf],
            "ci_low": [10.0, 300.0],
            "ci_high": [15.0, np.inf],
        }
    )


def test_convergence_points_and_censored_cap():
    ax = plots.plot_convergence(summary_frame(), label="alpha")
    points = [line for line in ax.lines if line.get_marker() in ("o", "^")]
    assert [list(p.get_ydata()) for p in points] == [[12.0], [600.0]]
    assert [list(p.get_xdata()) for p in points] == [[0], [1]]
    assert points[1].get_markerfacecolor() == "none"  # censored: beyond the runs' end
    (cap,) = [line for line in ax.lines if line.get_linestyle() == ":"]
    assert list(cap.get_ydata()) == [600.0, 600.0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.4", "0.6"]


def test_a_two_parameter_sweep_has_a_line_colour_and_legend_entry_per_value():
    rows = [
        {"config_id": f"{rules}/{ep}", "map": "map_b", "rules": rules, "ep_rule": ep,
         "learn_episodes": 600, "median_convergence_episode": 100.0 + ep + k,
         "ci_low": 90.0 + ep, "ci_high": 110.0 + ep + k}
        for k, rules in enumerate(("paper", "wall-follow", "tabu"))
        for ep in (10, 20, 25, 30, 40, 50, 75, 100, 150, 200, 300)
    ]  # fmt: skip
    ax = plots.plot_convergence_grid(
        pd.DataFrame(rows), x="ep_rule", hue="rules", names={"tabu": "rules: tabu"}
    )
    lines = [line for line in ax.lines if line.get_marker() == "o"]
    assert len(lines) == 3 and len({line.get_color() for line in lines}) == 3
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "paper", "wall-follow", "rules: tabu",
    ]  # fmt: skip
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks == ["10", "20", "25", "30", "40", "50", "75", "100", "150", "200", "300"]
    # evenly spaced values, each line set a little apart from its neighbour
    np.testing.assert_allclose(lines[1].get_xdata(), np.arange(11))
    np.testing.assert_allclose(lines[0].get_xdata(), np.arange(11) - 0.15)


def test_map_has_origin_lower_left_and_marks_start_goal_and_paths():
    blocked = np.zeros((3, 4), dtype=bool)
    blocked[0, 3] = True  # the cell x = 3, y = 0: bottom right
    ax = plots.plot_map(blocked, (0, 2), (3, 1), {"greedy": [(0, 2), (1, 2), (1, 1)]})
    (image,) = ax.images
    assert image.origin == "lower"
    assert np.array_equal(image.get_array(), blocked.astype(int))
    assert image.get_extent() == [-0.5, 3.5, -0.5, 2.5]
    lines = {line.get_label(): line for line in ax.lines}
    assert (list(lines["start"].get_xdata()), list(lines["start"].get_ydata())) == ([0], [2])
    assert (list(lines["goal"].get_xdata()), list(lines["goal"].get_ydata())) == ([3], [1])
    assert lines["start"].get_color() == "red" and lines["goal"].get_color() == "green"
    assert list(lines["greedy"].get_xydata().ravel()) == [0, 2, 1, 2, 1, 1]
    assert ax.get_aspect() == 1.0


def test_panel_figure_has_one_titled_panel_per_map_of_the_data():
    curves = pd.concat([curves_frame(), curves_frame().assign(map="map_b", config_id="c")])
    fig = plots.panel_figure(curves, label="config_id")
    assert [ax.get_title() for ax in fig.axes] == ["(a) map_a", "(b) map_b"]
    assert [len(ax.get_legend().get_texts()) for ax in fig.axes] == [3, 2]
    three = pd.concat([curves, curves_frame().assign(map="maze", config_id="d")])
    assert [ax.get_title() for ax in plots.panel_figure(three).axes] == [
        "(a) map_a", "(b) map_b", "(c) maze",
    ]  # fmt: skip
    with pytest.raises(ValueError, match="no rows"):
        plots.panel_figure(curves.iloc[:0])


def test_panel_figure_takes_the_plot_function():
    summary = pd.concat([summary_frame(), summary_frame().assign(map="map_b")])
    fig = plots.panel_figure(summary, plots.plot_convergence, label="alpha")
    assert [ax.get_xlabel() for ax in fig.axes] == ["alpha", "alpha"]


def test_heatmap_annotates_each_configuration_and_marks_censored_medians():
    summary = pd.DataFrame(
        {
            "map": "m",
            "alpha": [0.3, 0.3, 0.6, 0.6],
            "ep_rule": [10, 30, 10, 30],
            "median_convergence_episode": [40.0, 20.0, np.inf, 5.0],
        }
    )
    ax = plots.plot_heatmap(summary, x="alpha", y="ep_rule", x_label="α")
    texts = sorted(t.get_text() for t in ax.texts)
    assert texts == ["20", "40", "5", "not conv."]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["0.3", "0.6"]
    assert ax.get_xlabel() == "α" and ax.get_ylabel() == "ep_rule"


def figure() -> plt.Figure:
    curves = summaries.learning_curves(
        pd.DataFrame(
            {
                "experiment": "fig2",
                "config_id": "a",
                "map": "map_a",
                "method": "rsrl",
                "alpha": 0.5,
                "epsilon": 0.01,
                "gamma": 0.95,
                "ep_rule": 0,
                "r_goal": 1000.0,
                "r_rule_step": 1.0,
                "r_learn_step": -1.0,
                "seed": [0, 0, 1, 1],
                "episode": [1, 2, 1, 2],
                "phase": "learn",
                "steps": [20, 12, 30, 10],
                "return": [981.0, 989.0, 971.0, 991.0],
                "reached_goal": True,
                "shortest_path": 10,
            }
        ),
        n_boot=100,
    )
    return plots.panel_figure(pd.concat([curves, curves.assign(map="map_b", config_id="b")]))


def test_save_figure_writes_three_identical_files(tmp_path):
    fig = figure()
    first = plots.save_figure(fig, tmp_path / "one", "fig2")
    second = plots.save_figure(figure(), tmp_path / "two", "fig2")
    assert [path.name for path in first] == ["fig2.png", "fig2.svg", "fig2.pdf"]
    for a, b in zip(first, second, strict=True):
        assert a.read_bytes() == b.read_bytes()
        assert stat.S_IMODE(a.stat().st_mode) == 0o644
    assert first[0].read_bytes().startswith(b"\x89PNG")
    assert first[2].read_bytes().startswith(b"%PDF")
    assert b"<dc:date>" not in first[1].read_bytes()
    assert sorted(p.name for p in (tmp_path / "one").iterdir()) == [
        "fig2.pdf",
        "fig2.png",
        "fig2.svg",
    ]
    again = plots.save_figure(fig, tmp_path / "one", "fig2")
    assert [path.read_bytes() for path in again] == [path.read_bytes() for path in second]


def _png_size(data: bytes) -> tuple[int, int]:
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_a_settled_figure_keeps_its_layout_and_crops_as_tight_does():
    reference = io.BytesIO()
    figure().savefig(reference, format="png", dpi=100, bbox_inches="tight")
    fig = figure()
    assert fig.get_layout_engine() is not None
    area = plots.settle(fig, dpi=100)
    assert fig.get_layout_engine() is None  # each later save is one draw, with no layout pass
    positions = [ax.get_position().bounds for ax in fig.axes]
    shown = plots.png_bytes(fig, dpi=100)
    assert [ax.get_position().bounds for ax in fig.axes] == positions
    width, height = _png_size(shown)
    expected_width, expected_height = _png_size(reference.getvalue())
    assert abs(width - expected_width) <= 1 and abs(height - expected_height) <= 1
    assert abs(width - area.width * 100) <= 1 and abs(height - area.height * 100) <= 1
    assert plots.settle(fig, dpi=100) is area  # settled once for its size
    fig.set_size_inches(fig.get_size_inches() * 2)
    assert plots.settle(fig, dpi=100).width > 1.5 * area.width  # resized: settled again


def test_difference_figure_leaves_out_maps_that_are_not_estimable():
    from rsrl.publish import figures

    frame = pd.DataFrame({"map": ["m1", "m2", "m3"], "difference": [-3.0, np.nan, 2.0]})
    empty = pd.DataFrame({"map": ["m1"], "difference": [np.nan]})
    fig = figures.difference_figure({"a − b": frame, "c − d": empty}, "episodes")
    first, second = fig.axes
    assert sum(patch.get_height() for patch in first.patches) == 2
    assert first.get_title() == "a − b\n(1 of 3 maps not estimable)"
    assert not second.patches and second.get_title() == "c − d\n(1 of 1 maps not estimable)"
