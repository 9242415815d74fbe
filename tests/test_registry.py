"""The experiment registry: the paper's sweeps as data, ids, user files and bad entries."""

from __future__ import annotations

from pathlib import Path

import pytest

from rsrl.execution.registry import RegistryError, read_registry, select
from rsrl.execution.runner import Settings, plan
from rsrl.paper import STUDY

USER_MAP = "S....\n.#.#.\n....G\n"


def test_the_paper_registry_has_table_i_and_the_four_sweeps():
    experiments = STUDY.registry()
    assert list(experiments) == [
        "fig2", "fig3", "fig4", "fig5",
        "c4grid", "baselines", "rules", "heat", "families", "family_rules", "learners",
        "family_learners",
    ]  # fmt: skip
    ids = [c.config_id for c in experiments["fig2"].configurations]
    assert ids == [
        "fig2/map_a/alpha=0.4", "fig2/map_a/alpha=0.5", "fig2/map_a/alpha=0.6",
        "fig2/map_a/alpha=0.7", "fig2/map_b/alpha=0.08", "fig2/map_b/alpha=0.1",
        "fig2/map_b/alpha=0.12", "fig2/map_b/alpha=0.14",
    ]  # fmt: skip
    fig4_b = [
        c.learner.ep_rule for c in experiments["fig4"].configurations if c.grid.name == "map_b"
    ]
    assert fig4_b == [50, 100, 150, 200]
    fig3 = experiments["fig3"].configurations
    assert [c.learner.epsilon for c in fig3] == [0.01, 0.05, 0.1, 0.2] * 2
    assert {c.learner.alpha for c in fig3 if c.grid.name == "map_b"} == {0.12}


def test_table_i_values_and_qlearning_without_rule_phase():
    a, b = STUDY.base_config("map_a"), STUDY.base_config("map_b")
    assert (a.alpha, a.epsilon, a.gamma, a.ep_rule, a.r_rule_step) == (0.6, 0.01, 0.95, 40, 1.0)
    assert (b.alpha, b.epsilon, b.gamma, b.ep_rule, b.r_rule_step) == (0.12, 0.01, 0.95, 150, 0.1)
    assert a.r_goal == b.r_goal == 1000.0 and a.r_learn_step == b.r_learn_step == -1.0
    fig5 = {c.config_id: c.learner for c in STUDY.registry()["fig5"].configurations}
    assert fig5["fig5/map_b/method=qlearning"] == STUDY.base_config("map_b", "qlearning")
    assert fig5["fig5/map_b/method=qlearning"].ep_rule == 0
    assert fig5["fig5/map_b/method=rsrl"] == b
    assert STUDY.base_config("my_own_map") == a


def test_identical_configurations_across_figures_are_planned_once():
    paper = ("fig2", "fig3", "fig4", "fig5")
    configurations = [
        c for n, e in STUDY.registry().items() if n in paper for c in e.configurations
    ]
    assert len(configurations) == 28
    units = plan(configurations, Settings(seeds=100, episodes=600, root_seed=0, jobs=2, out=Path()))
    # Per map: Table I (in all four figures) + 3 alphas + 3 epsilons + 3 ep_rules + Q-learning.
    assert len({u.key for u in units}) == 22
    assert len(units) == 22 * 4  # 100 seeds in units of 25


def test_a_user_file_adds_its_own_sweep_over_any_map_and_parameter(tmp_path: Path):
    (tmp_path / "room.txt").write_text(USER_MAP)
    sweep = tmp_path / "mine.toml"
    sweep.write_text(
        "[base.room]\nalpha = 0.3\nep_rule = 5\n"
        '[[experiment]]\nname = "gammas"\ntitle = "Discount"\n'
        'panels = [{ map = "room.txt", set = { epsilon = 0.1 }, vary = { gamma = [0.8, 0.9], '
        'method = ["rsrl", "qlearning"] } }]\n'
    )
    experiments = STUDY.registry([sweep])
    assert list(experiments)[-1] == "gammas"
    configurations = experiments["gammas"].configurations
    assert [c.config_id for c in configurations] == [
        "gammas/room/gamma=0.8,method=rsrl", "gammas/room/gamma=0.8,method=qlearning",
        "gammas/room/gamma=0.9,method=rsrl", "gammas/room/gamma=0.9,method=qlearning",
    ]  # fmt: skip
    first, second = configurations[0].learner, configurations[1].learner
    assert (first.alpha, first.epsilon, first.ep_rule, first.gamma) == (0.3, 0.1, 5, 0.8)
    assert second.method == "qlearning" and second.ep_rule == 0
    assert select(experiments, ["gammas", "fig5", "gammas"])[1].name == "fig5"
    assert [e.name for e in select(experiments, ["all"])][-1] == "gammas"


def test_a_user_map_without_a_base_starts_from_map_a(tmp_path: Path):
    (tmp_path / "room.txt").write_text(USER_MAP)
    text = '[[experiment]]\nname = "x"\npanels = [{ map = "room.txt" }]\n'
    (configuration,) = read_registry(text, "x.toml", tmp_path)["x"].configurations
    assert configuration.config_id == "x/room/base"
    assert configuration.learner == STUDY.base_config("map_a")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[experiment]]\nname = 'x'\npanels = [{ map = 'map_a', vary = { alpah = [0.1] } }]",
         "x.toml: experiment 'x' panel 1: unknown parameter 'alpah'; allowed: method, alpha"),
        ("[[experiment]]\nname = 'x'\npanels = [{ map = 'map_a', vary = { alpha = [0.5, 1.5] } }]",
         "x.toml: experiment 'x' panel 1 (alpha=1.5): alpha = 1.5 is out of range; "
         "allowed: 0 < alpha <= 1"),
        ("[[experiment]]\nname = 'x'\npanels = [{ map = 'map_z' }]",
         "x.toml: experiment 'x' panel 1: "),
        ("[[experiment]]\nname = 'x'\npanels = [{ map = 'map_a', vary = { epsilon = [] } }]",
         "vary.epsilon must be a non-empty list"),
        ("[[experiment]]\nname = 'x'\npanels = []", "experiment 'x' needs a non-empty list"),
        ("[[experiment]]\npanels = [{ map = 'map_a' }]",
         "experiment 1: name = None is not a name; allowed: ASCII letters"),
        ("[[experiment]]\nname = 'all'\npanels = [{ map = 'map_a' }]", "not 'all'"),
        ("[[experiment]]\nname = 'x'\nfigure = 2\npanels = [{ map = 'map_a' }]",
         "experiment 1: unknown key 'figure'; allowed: name, title, description, seeds, panels"),
        ("[[experiment]]\nname = 'x'\npanels = [{ map = 'map_a', sweep = {} }]",
         "unknown key 'sweep'; allowed: map, family, set, vary"),
        ("[base.map_a]\nep_rule = 2.5\n", "[base.map_a]: ep_rule = 2.5 is not a whole number"),
        ("[[experiment]]\nname = 'x'\npanels = [{ map = 'map_a' }, { map = 'map_a' }]",
         "has configuration 'x/map_a/base' twice"),
        ("[[experiment]]\nname = 'x'\npanels = [{ map = 'map_a', "
         "vary = { method = ['qlearning'] }, set = { ep_rule = 3 } }]",
         "ep_rule = 3 with method qlearning"),
        ("experiment = [", "x.toml: not valid TOML"),
        ("[[experiment]]\nname = 'x'\npanels = [{ map = 'map_a', set = 5 }]",
         "'set' must be a table of parameters"),
        ("[[experiment]]\nname = 'x'\npanels = [{ map = 'map_a', vary = [1, 2] }]",
         "'vary' must be a table of parameters"),
        ("experiment = 5", "'experiment' must be an array of tables"),
        ("base = 5", "'base' must be tables [base.MAP]"),
        ("[[experiment]]\nname = '.hidden'\npanels = [{ map = 'map_a' }]",
         "is not a name; allowed: ASCII letters"),
        ("[[experiment]]\nname = 'a/b'\npanels = [{ map = 'map_a' }]",
         "is not a name; allowed: ASCII letters"),
        ("[[experiment]]\nname = 'résumé'\npanels = [{ map = 'map_a' }]",
         "name = 'résumé' is not a name; allowed: ASCII letters"),
        ("[[experiment]]\nname = '" + "x" * 65 + "'\npanels = [{ map = 'map_a' }]",
         "at most 64 characters"),
        ("[[experiment]]\nname = 'fig2'\npanels = [{ map = 'map_a' }]",
         "experiment 'fig2' is already defined in paper.toml"),
    ],
)  # fmt: skip
def test_bad_registry_entries_are_refused_with_a_clear_message(tmp_path, text, message):
    path = tmp_path / "x.toml"
    path.write_text(text)
    with pytest.raises(RegistryError) as caught:
        STUDY.registry([path])
    assert message in str(caught.value).replace(str(tmp_path) + "/", "")


def test_non_utf8_files_and_two_maps_with_one_name_are_refused(tmp_path: Path):
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\xff\xfe[[experiment]]")
    with pytest.raises(RegistryError, match=r"b\.toml:1:1: not text \(byte 0xff\); the exp"):
        STUDY.registry([binary])
    for folder, text in (("u1", USER_MAP), ("u2", "S.\n.G\n")):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "maze.txt").write_text(text)
    two = tmp_path / "two.toml"
    two.write_text(
        "[[experiment]]\nname = 'two'\npanels = [{ map = 'u1/maze.txt' }, "
        "{ map = 'u2/maze.txt', set = { alpha = 0.5 } }]\n"
    )
    with pytest.raises(RegistryError, match="two different maps are named 'maze'; rename one"):
        STUDY.registry([two])


def test_an_unknown_experiment_name_is_refused():
    with pytest.raises(RegistryError, match="unknown experiment 'fig9'; allowed: fig2, fig3, fig4"):
        select(STUDY.registry(), ["fig9"])


def test_a_sweep_over_the_baselines_and_the_memory_rules(tmp_path: Path):
    (tmp_path / "room.txt").write_text(USER_MAP)
    sweep = tmp_path / "baselines.toml"
    sweep.write_text(
        "[base.room]\nep_rule = 7\n"
        '[[experiment]]\nname = "b"\n'
        'panels = [{ map = "room.txt", set = { rules = "tabu" }, vary = { method = ["rsrl", '
        '"random-trials", "heuristic-init", "optimistic-init"] } }, '
        '{ map = "room.txt", set = { method = "optimistic-init", q_init = 20.0 } }]\n'
    )
    learners = [c.learner for c in STUDY.registry([sweep])["b"].configurations]
    assert [(c.method, c.ep_rule, c.rules) for c in learners] == [
        ("rsrl", 7, "tabu"), ("random-trials", 7, "tabu"), ("heuristic-init", 0, "tabu"),
        ("optimistic-init", 0, "tabu"), ("optimistic-init", 0, "paper"),
    ]  # fmt: skip
    assert learners[-1].q_init == 20.0
    sweep.write_text(
        '[[experiment]]\nname = "b"\npanels = [{ map = "room.txt", set = { q_init = 20.0 } }]\n'
    )
    with pytest.raises(RegistryError, match="q_init = 20 with method rsrl"):
        STUDY.registry([sweep])


FAMILY_FILE = """
[[map_family]]
name = "tiny"
family = "blocks"
count = 3
seed = 5
walks = 50
folder = "maps/tiny"

[[experiment]]
name = "onfamily"
seeds = 7
panels = [{ family = "tiny", vary = { method = ["rsrl", "qlearning"] } }]
"""


def test_a_map_family_is_generated_once_into_its_folder_and_read_back(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text(FAMILY_FILE)
    experiment = STUDY.registry([path])["onfamily"]
    names = sorted({c.grid.name for c in experiment.configurations})
    assert names == ["blocks-s5-000", "blocks-s5-001", "blocks-s5-002"]
    assert len(experiment.configurations) == 3 * 2
    assert {c.seeds for c in experiment.configurations} == {7}
    assert {c.family for c in experiment.configurations} == {"tiny"}
    assert (tmp_path / "maps" / "tiny" / "MANIFEST.json").is_file()
    again = STUDY.registry([path])["onfamily"]
    assert [c.grid.text for c in again.configurations] == [
        c.grid.text for c in experiment.configurations
    ]
    path.write_text(FAMILY_FILE.replace("seed = 5", "seed = 6"))
    with pytest.raises(RegistryError, match="holds another family"):
        STUDY.registry([path])


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (('family = "tiny"', 'family = "huge"'), "family 'huge' is not declared"),
        (('{ family = "tiny",', '{ map = "map_a", family = "tiny",'), "not both"),
        (("count = 3", "count = 0"), "count"),
        (("seeds = 7", "seeds = 0"), "seeds = 0 is out of range"),
    ],
)
def test_bad_family_declarations_are_refused(tmp_path, change, message):
    path = tmp_path / "study.toml"
    path.write_text(FAMILY_FILE.replace(*change))
    with pytest.raises(RegistryError, match=message):
        STUDY.registry([path])
