"""A study plugs into the generic stages: its registries, bases and pages, none of the paper's."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from rsrl.execution.registry import RegistryFile
from rsrl.paper import STUDY
from rsrl.publish.study import SWEEP_NOTEBOOK, Report, Study, load_study

ROOM = "S...\n....\n...G\n"
OWN = """
[base.room]
alpha = 0.3
ep_rule = 5

[[experiment]]
name = "roomy"
title = "A room of its own"
panels = [{ map = "room.txt", vary = { epsilon = [0.0, 0.1] } }]
"""


@pytest.fixture
def own_study(tmp_path: Path) -> Study:
    (tmp_path / "room.txt").write_text(ROOM)
    registry = RegistryFile("own.toml", OWN, tmp_path)
    page = Report("roomy", "Roomy", SWEEP_NOTEBOOK, ("roomy",))
    return Study("own", "My study", "Mine.", (registry,), {"roomy": page}, required=("roomy",))


def test_a_second_study_brings_its_experiments_and_bases_and_not_the_papers(own_study: Study):
    registry = own_study.registry()
    assert list(registry) == ["roomy"]
    learners = [c.learner for c in registry["roomy"].configurations]
    assert [(c.alpha, c.ep_rule, c.epsilon) for c in learners] == [(0.3, 5, 0.0), (0.3, 5, 0.1)]
    assert own_study.base_config("room").alpha == 0.3
    assert own_study.base_config("map_b") == STUDY.base_config("my_own_map")  # no paper bases
    assert own_study.defines(registry["roomy"])
    assert not STUDY.defines(registry["roomy"])


def test_a_users_file_reads_on_top_of_the_studys_bases(own_study: Study, tmp_path: Path):
    mine = tmp_path / "mine.toml"
    mine.write_text(
        '[[experiment]]\nname = "mine"\ntitle = "t"\n'
        'panels = [{ map = "room.txt", set = { epsilon = 0.2 } }]\n'
    )
    (configuration,) = own_study.registry([mine])["mine"].configurations
    assert (configuration.learner.alpha, configuration.learner.epsilon) == (0.3, 0.2)
    assert not own_study.defines(own_study.registry([mine])["mine"])


def test_the_paper_is_a_study_found_by_its_import_path():
    assert load_study("rsrl.paper") is STUDY
    assert load_study("rsrl.paper:STUDY") is STUDY
    assert {"fig2", "fig5", "families"} <= set(STUDY.registry())
    assert STUDY.base_config("map_b").alpha == 0.12
    assert STUDY.base_config("map_b", "qlearning").ep_rule == 0


def test_a_user_study_module_is_loaded_and_anything_else_refused(tmp_path, monkeypatch):
    (tmp_path / "my_study.py").write_text(
        "from rsrl.publish.study import Study\n"
        "STUDY = Study('my_study', 'Mine', '', (), {})\n"
        "NOT_A_STUDY = 3\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        assert load_study("my_study").title == "Mine"
        with pytest.raises(ValueError, match="my_study:NOT_A_STUDY: not a study"):
            load_study("my_study:NOT_A_STUDY")
    finally:
        sys.modules.pop("my_study", None)
