"""Claims declared as data, decided on hand-made run tables: the paper's C2–C5 and the registry's
validation of claim declarations."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_analysis import NOISE, episodes_by, fig5, runs_table, sweep

from rsrl import claims
from rsrl.experiments.registry import RegistryError, load_registry, read_registry

PAPER_CLAIMS = [c for e in load_registry().values() for c in e.claims]


def decide(claim_id: str, runs: pd.DataFrame) -> list[claims.Claim]:
    """The paper's claim `claim_id` (every declaration with that id) decided on `runs`."""
    return [row for spec in PAPER_CLAIMS if spec.id == claim_id for row in claims.check(runs, spec)]


def test_claim_c2_both_verdicts():
    alphas = [0.4, 0.5, 0.6]
    good = sweep("alpha", alphas, episodes_by([20, 15, 10]), experiment="fig2")
    (claim,) = decide("C2", good)
    assert (claim.claim, claim.map, claim.verdict) == ("C2", "map_a", "reproduced")
    assert "alpha 0.6 − 0.4" in claim.evidence
    slower = sweep("alpha", alphas, episodes_by([10, 15, 20]), experiment="fig2")
    assert decide("C2", slower)[0].verdict == "not reproduced"
    censored = episodes_by([20, 15, 10])
    censored[0][:3] = [np.nan] * 3
    not_all = sweep("alpha", alphas, censored, experiment="fig2")
    assert decide("C2", not_all)[0].verdict == "not reproduced"


def test_claim_c3_both_verdicts():
    epsilons = [0.01, 0.1, 0.2]
    episodes = episodes_by([10, 10, 10])

    def returns(levels: list[float]) -> pd.DataFrame:
        return pd.concat(
            runs_table(
                f"e={e}",
                runs,
                experiment="fig3",
                epsilon=e,
                mean_return=[level - n for n in NOISE],
            )
            for e, runs, level in zip(epsilons, episodes, levels, strict=True)
        )

    (lower,) = decide("C3", returns([950.0, 900.0, 850.0]))
    assert lower.verdict == "reproduced"
    assert "0.2 − 0.01" in lower.evidence
    assert decide("C3", returns([950.0, 960.0, 850.0]))[0].verdict == "not reproduced"


def fig4(map_b_medians: list[float]) -> pd.DataFrame:
    return pd.concat(
        [
            sweep("ep_rule", [20, 30, 40, 50], episodes_by([8, 5, 5, 5]), experiment="fig4"),
            sweep(
                "ep_rule",
                [50, 100, 150, 200],
                episodes_by(map_b_medians),
                experiment="fig4",
                map_name="map_b",
            ),
        ]
    )


def test_claim_c4_both_verdicts():
    claims = decide("C4", fig4([40, 20, 10, 10]))
    assert [(c.map, c.verdict) for c in claims] == [
        ("map_a", "reproduced"),
        ("map_b", "reproduced"),
        ("map_a vs map_b", "reproduced"),
    ]
    # map_a saturates at 30 (more does not help), map_b still gains beyond 100
    assert "(20, 30]" in claims[2].evidence and "(100, 150]" in claims[2].evidence
    flat = decide("C4", fig4([10, 10, 10, 10]))
    assert [c.verdict for c in flat] == ["reproduced", "not reproduced", "not reproduced"]
    # map_b gains only at its first step: it stops in (50, 100], above map_a's (20, 30]
    early = decide("C4", fig4([20, 10, 10, 10]))
    assert early[2].verdict == "reproduced"


def test_claim_c4_saturating_at_the_largest_value_is_open_ended():
    runs = sweep("ep_rule", [20, 30], episodes_by([8, 5]), experiment="fig4")
    harder = sweep("ep_rule", [50, 100], episodes_by([9, 5]), experiment="fig4", map_name="map_b")
    runs = pd.concat([runs, harder])
    claims = decide("C4", runs)
    assert "(20, inf]" in claims[2].evidence
    assert claims[2].verdict == "not reproduced"


def test_claim_c5_both_verdicts():
    faster = fig5([5, 6, 7, 5, 6, 7], [50, 60, np.nan, 55, 65, 70])
    (claim,) = decide("C5", faster)
    assert claim.verdict == "reproduced"
    assert "1 Q-learning runs censored" in claim.evidence
    slower = fig5([50, 60, 70, 55, 65, 70], [5, 6, 7, 5, 6, 7])
    assert decide("C5", slower)[0].verdict == "not reproduced"
    neither = fig5([np.nan] * 4, [np.nan] * 4)
    assert decide("C5", neither)[0].verdict == "not reproduced"


def test_claims_table_decides_each_present_experiment():
    runs = pd.concat(
        [
            sweep("alpha", [0.4, 0.6], episodes_by([20, 10]), experiment="fig2"),
            fig4([40, 20, 10, 10]),
            fig5([5, 6, 7], [50, 60, 70]),
        ]
    )
    table = claims.claims_table(runs, PAPER_CLAIMS, n_boot=200)
    assert list(table.columns) == ["claim", "map", "verdict", "criterion", "evidence"]
    assert list(table.claim) == ["C2", "C4", "C4", "C4", "C5"]
    assert set(table.verdict) == {"reproduced"}
    assert table.criterion.str.endswith(".").all()


def test_increasing_direction_and_categorical_compare_from_a_declaration():
    runs = fig5([50, 60, 70, 55, 65, 75], [5, 6, 7, 5, 6, 7])
    slower = claims.TrendClaim(
        id="X", experiment="fig5", parameter="method", compare=("rsrl", "qlearning"),
        direction="increasing",
    )  # fmt: skip
    (row,) = claims.check(runs, slower)
    assert row.verdict == "reproduced"
    assert "lies above 0" in row.criterion and "RSRL − Q-learning" in row.criterion
    (opposite,) = claims.check(
        runs, claims.TrendClaim(**{**slower.__dict__, "direction": "decreasing"})
    )
    assert opposite.verdict == "not reproduced"


def test_a_claim_of_another_experiment_gives_no_row():
    runs = fig5([5, 6, 7], [50, 60, 70])
    assert decide("C2", runs) == []


USER_FILE = """
[[experiment]]
name = "mine"
panels = [{ map = "map_a", vary = { gamma = [0.8, 0.9] } }]
"""


@pytest.mark.parametrize(
    ("claim", "message"),
    [
        (
            'id = "G"\nexperiment = "mine"\nparameter = "gamma"\nkind = "odd"',
            "kind = 'odd' is unknown",
        ),
        (
            'id = "G"\nexperiment = "mine"\nparameter = "gamma"\nmetric = "speed"',
            "metric = 'speed'",
        ),
        ('id = "G"\nexperiment = "mine"\nparameter = "gamma"\ncolour = 1', "unknown key 'colour'"),
        ('id = "G"\nexperiment = "other"\nparameter = "gamma"', "names experiment 'other'"),
        ('id = "G"\nexperiment = "mine"\nparameter = "alpha"', "does not vary"),
        ('id = "G"\nexperiment = "mine"\nparameter = "gamma"\nstatistic = "mean"', "censored"),
        ('id = "G"\nexperiment = "mine"\nparameter = "gamma"\nall_converge = 2', "all_converge"),
        ('experiment = "mine"\nparameter = "gamma"', "needs id"),
    ],
)
def test_bad_claim_declarations_are_refused_naming_the_field(claim: str, message: str):
    with pytest.raises(RegistryError, match=message):
        read_registry(USER_FILE + "\n[[claim]]\n" + claim + "\n", "my.toml", base_dir=None)


def test_a_user_claim_is_attached_to_its_experiment():
    text = USER_FILE + '\n[[claim]]\nid = "G1"\nexperiment = "mine"\nparameter = "gamma"\n'
    (claim,) = read_registry(text, "my.toml", base_dir=None)["mine"].claims
    assert claim == claims.TrendClaim(id="G1", experiment="mine", parameter="gamma")


def test_censored_values_at_both_ends_still_compare_in_order():
    censored = episodes_by([20, 20, 10])
    censored[0] = [np.nan] * 6
    censored[1] = [np.nan] * 6
    runs = sweep("ep_rule", [20, 30, 40], censored, experiment="fig4")
    (row,) = decide("C4", runs)
    assert "20: inf, 30: inf, 40: 11" in row.evidence
    assert row.verdict == "reproduced"
