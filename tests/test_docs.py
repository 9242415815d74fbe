"""The documents that state the semantics agree with the declarations they describe."""

from __future__ import annotations

import re
from pathlib import Path

from rsrl.model.config import PARAMETERS, parameters_markdown

DOCS = Path(__file__).resolve().parents[1] / "docs"
TABLE = re.compile(
    r"<!-- parameters: generated from rsrl\.model\.config\.parameters_markdown\(\) -->\n"
    r"(.*?)<!-- end of parameters -->",
    re.S,
)


def test_the_semantics_state_every_parameter_as_declared():
    text = (DOCS / "semantics.md").read_text()
    (table,) = TABLE.findall(text)
    assert table == parameters_markdown(), "docs/semantics.md: regenerate its parameter table"


def test_the_generated_table_has_a_row_per_declared_parameter_with_its_range():
    rows = parameters_markdown().splitlines()[2:]
    assert [row.split("|")[1].strip(" `") for row in rows] == list(PARAMETERS)
    alpha = next(row for row in rows if row.startswith("| `alpha`"))
    assert "| α | `0.6` | 0 < alpha <= 1 |" in alpha
