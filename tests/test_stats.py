"""Tests of rsrl.statistics.inference: hand-computed small cases, independent references
(statsmodels, which rsrl does not use, and exact enumeration), and scipy where it has the same
estimate."""

from __future__ import annotations

import itertools
import math
from collections import Counter

import numpy as np
import pytest
from scipy import stats as scipy_stats
from statsmodels.duration.survfunc import SurvfuncRight
from statsmodels.stats.descriptivestats import sign_test as sm_sign_test
from statsmodels.stats.multitest import multipletests

from rsrl.statistics import inference
from rsrl.statistics.inference import (
    CONTRADICTED,
    INCONCLUSIVE,
    LOSS,
    REPRODUCED,
    TIE,
    UNDECIDABLE,
    WIN,
)
from rsrl.statistics.resampled_survival import resampled_survival


def flags(*values: int) -> np.ndarray:
    return np.array(values, dtype=bool)


# --- generator and percentile interval ---------------------------------------------------------


def test_generator_from_a_seed_sequence_or_passed_through():
    expected = np.random.default_rng(np.random.SeedSequence(7)).random(3)
    np.testing.assert_array_equal(inference.generator(7).random(3), expected)
    rng = np.random.default_rng(1)
    assert inference.generator(rng) is rng


def test_percentile_interval_is_order_statistics():
    low, high = inference.percentile_interval(np.arange(1.0, 101.0)[::-1], confidence=0.9)
    assert (low, high) == (5.0, 95.0)  # k = ceil(100 * 0.05) = 5, ceil(100 * 0.95) = 95
    low, high = inference.percentile_interval([1.0, 2.0, np.inf, np.inf], confidence=0.5)
    assert (low, high) == (1.0, np.inf)
    with pytest.raises(ValueError, match="confidence = 1"):
        inference.percentile_interval([1.0], confidence=1)


# --- paired outcomes and the sign test ---------------------------------------------------------


def test_paired_outcomes_each_rule():
    t_a = [1, 3, 4, 5, 2, 7, 3, 6]
    censored_a = flags(0, 0, 0, 1, 1, 1, 0, 1)
    t_b = [2, 3, 1, 6, 2, 7, 3, 4]
    censored_b = flags(0, 0, 1, 0, 0, 1, 1, 0)
    outcomes = inference.paired_outcomes(t_a, censored_a, t_b, censored_b)
    assert list(outcomes) == [
        WIN,  # 1 < 2, both observed
        TIE,  # 3 = 3
        UNDECIDABLE,  # a at 4, b censored at 1: b's event may come before or after
        UNDECIDABLE,  # a censored at 5, b at 6
        LOSS,  # a censored at 2, b at 2: b is first
        UNDECIDABLE,  # both censored
        WIN,  # a at 3, b censored at 3: b comes later
        LOSS,  # a censored at 6, b at 4
    ]
    assert inference.count_outcomes(outcomes) == inference.OutcomeCounts(
        wins=2, losses=2, ties=1, undecidable=3
    )


def test_paired_outcomes_are_antisymmetric():
    rng = np.random.default_rng(3)
    t_a, t_b = rng.integers(1, 6, 50), rng.integers(1, 6, 50)
    c_a, c_b = rng.random(50) < 0.3, rng.random(50) < 0.3
    forward = inference.paired_outcomes(t_a, c_a, t_b, c_b)
    backward = inference.paired_outcomes(t_b, c_b, t_a, c_a)
    swap = {WIN: LOSS, LOSS: WIN, TIE: TIE, UNDECIDABLE: UNDECIDABLE}
    assert [swap[o] for o in forward] == list(backward)
    assert set(forward) == {WIN, LOSS, TIE, UNDECIDABLE}


@pytest.mark.parametrize(
    ("t_a", "censored_a", "t_b", "message"),
    [
        ([1.0, np.nan], flags(0, 1), [1.0, 2.0], r"a: time\[1\] = nan"),
        ([1.0, -1.0], flags(0, 0), [1.0, 2.0], r"a: time\[1\] = -1"),
        ([1.0, 2.0], np.array([0, 1]), [1.0, 2.0], "censored booleans"),
        ([1.0, 2.0], flags(0, 0), [1.0, 2.0, 3.0], "b: times and censored"),
    ],
)
def test_paired_outcomes_refuse_bad_input(t_a, censored_a, t_b, message):
    with pytest.raises(ValueError, match=message):
        inference.paired_outcomes(t_a, censored_a, t_b, flags(0, 0))


def test_count_outcomes_refuses_unknown_labels():
    with pytest.raises(ValueError, match="unknown outcomes"):
        inference.count_outcomes(["win", "draw"])


def test_sign_test_hand_computed():
    # P(X >= 8), X ~ Bin(10, 1/2): (45 + 10 + 1) / 1024
    greater = inference.sign_test(8, 2)
    assert greater == inference.SignTest(8, 2, "greater", 0.8, 56 / 1024)
    assert inference.sign_test(8, 2, "less").p_value == pytest.approx(1013 / 1024)
    assert inference.sign_test(8, 2, "two-sided").p_value == pytest.approx(112 / 1024)
    assert inference.sign_test(3, 0).p_value == pytest.approx(1 / 8)


def test_sign_test_without_decidable_pairs_has_no_evidence():
    result = inference.sign_test(0, 0)
    assert np.isnan(result.statistic)
    assert result.p_value == 1.0


def test_sign_test_refuses_bad_input():
    with pytest.raises(ValueError, match="alternative = 'more'"):
        inference.sign_test(3, 1, "more")
    with pytest.raises(ValueError, match="must not be negative"):
        inference.sign_test(-1, 3)


# --- Kaplan–Meier and the restricted mean ------------------------------------------------------

TIMES = np.array([1, 2, 2, 5, 3, 5.0])
CENSORED = flags(0, 0, 0, 0, 1, 1)
"""Events at 1, 2, 2, 5; censored at 3 and 5 (one event and one censoring tie at 5)."""


def test_kaplan_meier_hand_computed():
    curve = inference.kaplan_meier(TIMES, CENSORED)
    assert list(curve.columns) == ["time", "at_risk", "events", "censored", "survival"]
    assert list(curve["time"]) == [1, 2, 3, 5]
    assert list(curve["at_risk"]) == [6, 5, 3, 2]  # the run censored at 5 is at risk at 5
    assert list(curve["events"]) == [1, 2, 0, 1]
    assert list(curve["censored"]) == [0, 0, 1, 1]
    np.testing.assert_allclose(curve["survival"], [5 / 6, 1 / 2, 1 / 2, 1 / 4])


def test_kaplan_meier_agrees_with_scipy_on_random_censored_data():
    rng = np.random.default_rng(11)
    times = rng.integers(1, 15, 80).astype(float)
    censored = rng.random(80) < 0.35
    curve = inference.kaplan_meier(times, censored)
    reference = scipy_stats.ecdf(
        scipy_stats.CensoredData(uncensored=times[~censored], right=times[censored])
    ).sf
    np.testing.assert_allclose(curve["survival"], reference.evaluate(curve["time"]), rtol=1e-12)


def test_kaplan_meier_agrees_with_statsmodels():
    rng = np.random.default_rng(21)
    times = rng.integers(1, 20, 90).astype(float)
    censored = rng.random(90) < 0.3
    curve = inference.kaplan_meier(times, censored)
    reference = SurvfuncRight(times, (~censored).astype(int))
    np.testing.assert_allclose(curve.loc[curve.events > 0, "time"], reference.surv_times)
    np.testing.assert_allclose(
        curve.loc[curve.events > 0, "survival"], reference.surv_prob, rtol=1e-12
    )


def test_restricted_mean_is_the_area_under_statsmodels_curve():
    rng = np.random.default_rng(22)
    times = rng.integers(1, 40, 80).astype(float)
    censored = rng.random(80) < 0.35
    horizon = float(times[censored].min())
    reference = SurvfuncRight(times, (~censored).astype(int))
    edges = np.concatenate(([0.0], reference.surv_times[reference.surv_times < horizon], [horizon]))
    levels = np.concatenate(([1.0], reference.surv_prob[reference.surv_times < horizon]))
    expected = float(np.sum(levels * np.diff(edges)))
    assert inference.restricted_mean(times, censored, horizon) == pytest.approx(expected, rel=1e-12)


def test_restricted_mean_is_the_area_under_scipys_curve():
    rng = np.random.default_rng(12)
    times = rng.integers(1, 30, 70).astype(float)
    censored = rng.random(70) < 0.4
    times[-1], censored[-1] = 29, False  # the curve is known up to the horizon
    curve = scipy_stats.ecdf(
        scipy_stats.CensoredData(uncensored=times[~censored], right=times[censored])
    ).sf
    grid = np.arange(0, 25, 0.25)  # S is constant between integers: a left sum is exact
    expected = np.sum(curve.evaluate(grid)) * 0.25
    assert inference.restricted_mean(times, censored, 25) == pytest.approx(expected, rel=1e-12)


def test_restricted_mean_hand_computed():
    # S = 1 on [0, 1), 5/6 on [1, 2), 1/2 on [2, 5)
    assert inference.restricted_mean(TIMES, CENSORED, 5) == pytest.approx(1 + 5 / 6 + 3 / 2)
    assert inference.restricted_mean(TIMES, CENSORED, 4) == pytest.approx(1 + 5 / 6 + 2 / 2)
    assert inference.restricted_mean(TIMES, CENSORED, 0.5) == pytest.approx(0.5)


def test_restricted_mean_with_a_common_horizon_is_the_mean_of_capped_times():
    rng = np.random.default_rng(5)
    times = rng.integers(1, 40, 60).astype(float)
    censored = times > 30
    times[censored] = 30  # every censored run at the common horizon
    expected = np.minimum(times, 30).mean()
    assert inference.restricted_mean(times, censored, 30) == pytest.approx(expected, rel=1e-12)


def test_restricted_mean_beyond_the_data():
    # every run observed: the curve is 0 after the last event and the horizon may lie beyond
    assert inference.restricted_mean([1.0, 2.0], flags(0, 0), 9) == pytest.approx(1.5)
    with pytest.raises(ValueError, match="horizon = 6 lies beyond the last observed time 5"):
        inference.restricted_mean(TIMES, CENSORED, 6)
    with pytest.raises(ValueError, match="horizon = 0 must be positive"):
        inference.restricted_mean(TIMES, CENSORED, 0)
    with pytest.raises(ValueError, match="at least one run"):
        inference.restricted_mean([], flags(), 3)


def test_paired_rmst_difference_keeps_the_pairing():
    # a and b identical run by run: every paired replicate differs by exactly 0
    result = inference.paired_rmst_difference(
        TIMES, CENSORED, TIMES, CENSORED, 5, seed=0, n_boot=300
    )
    assert (result.estimate, result.ci_low, result.ci_high) == (0.0, 0.0, 0.0)
    assert result.pairs == 6


def test_paired_rmst_difference_equals_a_loop_over_resampled_pairs():
    rng = np.random.default_rng(2)
    t_a, t_b = rng.integers(1, 20, 30).astype(float), rng.integers(5, 25, 30).astype(float)
    c_a, c_b = t_a > 15, t_b > 15
    t_a[c_a], t_b[c_b] = 15, 15
    result = inference.paired_rmst_difference(t_a, c_a, t_b, c_b, 15, seed=4, n_boot=200)
    indices = inference.generator(4).integers(0, 30, size=(200, 30))
    replicates = [
        inference.restricted_mean(t_a[i], c_a[i], 15)
        - inference.restricted_mean(t_b[i], c_b[i], 15)
        for i in indices
    ]
    low, high = inference.percentile_interval(replicates)
    assert result.ci_low == pytest.approx(low, abs=1e-12)
    assert result.ci_high == pytest.approx(high, abs=1e-12)
    assert result.rmst_a == pytest.approx(np.minimum(t_a, 15).mean())
    assert result.estimate == pytest.approx(result.rmst_a - result.rmst_b)
    assert result.ci_low <= result.estimate <= result.ci_high < 0  # a is faster here
    again = inference.paired_rmst_difference(
        t_a, c_a, t_b, c_b, 15, seed=np.random.default_rng(np.random.SeedSequence(4)), n_boot=200
    )
    assert again == result


@pytest.mark.parametrize("runs", [1, 2, 7, 100])
def test_compiled_resampled_curves_equal_the_plain_risk_table_bit_for_bit(runs):
    # The restricted means of resamples come from `resampled_survival`, a compiled loop; the
    # whole-array definition (`_risk_table`, `_survival_curve`) is its reference. Ties, zero
    # times, all-censored and no-censored arms, and resamples that miss times all occur here.
    rng = np.random.default_rng(runs)
    for censoring in (0.0, 0.3, 1.0):
        times = rng.integers(0, 12, runs).astype(float)
        censored = rng.random(runs) < censoring
        samples = rng.integers(0, runs, size=(300, runs))
        unique, at_risk, events = inference._risk_table(times, censored, samples)
        plain = inference._survival_curve(at_risk, events)
        _, slot = np.unique(times, return_inverse=True)
        compiled = resampled_survival(slot, (~censored).astype(float), samples, len(unique))
        np.testing.assert_array_equal(compiled, plain)
        horizon = float(unique[-1]) + 1
        np.testing.assert_array_equal(
            inference._resampled_rmst(times, censored, samples, horizon),
            inference._area(unique, plain, horizon),
        )
    with pytest.raises(IndexError, match=r"run indices must lie in \[0, runs\)"):
        inference._resampled_rmst(times, censored, np.array([[0, runs]]), 1.0)
    with pytest.raises(IndexError, match="run indices"):
        resampled_survival(slot, np.ones(runs), np.zeros((1, 1), dtype=np.int64), 0)


def test_an_arms_resampled_means_are_kept_for_a_number_seed_and_drawn_anew_from_a_stream():
    rng = np.random.default_rng(8)
    arms = [rng.integers(1, 30, 40).astype(float) for _ in range(3)]
    flags = [times > 25 for times in arms]
    inference._kept_rmst.cache_clear()
    first = inference.paired_rmst_difference(arms[0], flags[0], arms[1], flags[1], 25, seed=3)
    second = inference.paired_rmst_difference(arms[0], flags[0], arms[2], flags[2], 25, seed=3)
    assert inference._kept_rmst.cache_info().hits == 1  # arm 0's means, resampled alike
    for result, other in ((first, 1), (second, 2)):
        stream = np.random.default_rng(np.random.SeedSequence(3))  # the same draws, not kept
        assert result == inference.paired_rmst_difference(
            arms[0], flags[0], arms[other], flags[other], 25, seed=stream
        )
    kept = inference._kept_rmst(arms[0].tobytes(), flags[0].tobytes(), 25.0, (3, 40, 2000))
    with pytest.raises(ValueError, match="read-only"):
        kept[0] = 0.0
    stream = np.random.default_rng(5)
    once, twice = (
        inference.paired_rmst_difference(arms[0], flags[0], arms[1], flags[1], 25, seed=stream)
        for _ in range(2)
    )
    assert (once.ci_low, once.ci_high) != (twice.ci_low, twice.ci_high)  # the stream advanced
    best = inference.cheapest_column(np.column_stack(arms), np.column_stack(flags), 25, seed=3)
    assert inference._kept_rmst.cache_info().hits >= 2  # arms 0 and 1 again
    drawn = inference.cheapest_column(
        np.column_stack(arms), np.column_stack(flags), 25,
        seed=np.random.default_rng(np.random.SeedSequence(3)),
    )  # fmt: skip
    assert (best.best, best.undetermined) == (drawn.best, drawn.undetermined)
    np.testing.assert_array_equal(best.shares, drawn.shares)


def test_paired_rmst_difference_refuses_bad_input():
    with pytest.raises(ValueError, match="same, nonzero number of pairs"):
        inference.paired_rmst_difference(TIMES, CENSORED, TIMES[:3], CENSORED[:3], 5, seed=0)
    with pytest.raises(ValueError, match="n_boot = 0"):
        inference.paired_rmst_difference(TIMES, CENSORED, TIMES, CENSORED, 5, seed=0, n_boot=0)


def test_paired_comparison_combines_counts_sign_tests_and_rmst():
    t_a = np.array([1, 2, 3, 4, 5, 6, 9, 9.0])
    c_a = flags(0, 0, 0, 0, 0, 0, 1, 1)
    t_b = np.array([2, 3, 4, 5, 1, 9, 9, 2.0])
    c_b = flags(0, 0, 0, 0, 0, 1, 1, 0)
    result = inference.paired_comparison(t_a, c_a, t_b, c_b, 9, seed=3, n_boot=100)
    # wins: pairs 0-3 and 5 (6 before b's censoring at 9); losses: 4 and 7; undecidable: 6
    assert result.counts == inference.OutcomeCounts(wins=5, losses=2, ties=0, undecidable=1)
    assert result.faster.p_value == pytest.approx((21 + 7 + 1) / 128)  # P(X ≥ 5), n = 7
    assert result.slower.p_value == pytest.approx(1 - (7 + 1) / 128)  # P(X ≤ 5)
    # restricted means up to 9 by hand: a's curve drops by 1/8 at 1 … 6 and is 2/8 from 6 to 9
    rmst_a = 1 + 7 / 8 + 6 / 8 + 5 / 8 + 4 / 8 + 3 / 8 + 3 * 2 / 8
    # b: events at 1, 2, 2, 3, 4, 5; censored at 9 (twice); S = 7/8, 5/8, 4/8, 3/8, 2/8
    rmst_b = 1 + 7 / 8 + 5 / 8 + 4 / 8 + 3 / 8 + 4 * 2 / 8
    assert (result.rmst.rmst_a, result.rmst.rmst_b) == (
        pytest.approx(rmst_a),
        pytest.approx(rmst_b),
    )
    assert result.rmst.estimate == pytest.approx(rmst_a - rmst_b)
    assert result.rmst.ci_low <= result.rmst.estimate <= result.rmst.ci_high


def test_common_horizon_is_the_earliest_censoring_else_the_largest_time():
    assert inference.common_horizon([[5.0, 7.0], [50.0, 400.0]], [flags(0, 0), flags(0, 0)]) == 400
    assert inference.common_horizon([[5.0, 7.0], [50.0, 91.0]], [flags(0, 1), flags(0, 1)]) == 7
    with pytest.raises(ValueError, match="each with at least one run"):
        inference.common_horizon([[1.0], []], [flags(0), flags()])


def test_any_event_before_the_horizon():
    times, censored = [[9.0, 9.0], [12.0, 9.0]], [flags(1, 1), flags(0, 1)]
    assert not inference.any_event_before(times, censored, 9)  # the only event is after it
    assert inference.any_event_before(times, censored, 12.5)


def test_pair_scores_count_ties_and_undecidable_pairs_as_half():
    np.testing.assert_array_equal(
        inference.pair_scores([WIN, LOSS, TIE, UNDECIDABLE]), [1.0, 0.0, 0.5, 0.5]
    )
    with pytest.raises(ValueError, match="unknown outcomes"):
        inference.pair_scores(["draw"])


def test_hierarchical_mean_pools_and_resamples_groups_then_values():
    groups = [[1.0, 0.0, 1.0, 1.0], [0.0, 0.5]]
    estimate, low, high = inference.hierarchical_mean(groups, seed=2, n_boot=300)
    assert estimate == pytest.approx(3.5 / 6)
    # a loop drawing groups, then values within each drawn group, from the same stream
    rng = inference.generator(2)
    picks = rng.integers(0, 2, size=(300, 2))
    uniforms = rng.random((300, 2, 4))
    replicates = []
    for b in range(300):
        drawn = [groups[g] for g in picks[b]]
        values = [g[int(u * len(g))] for g, row in zip(drawn, uniforms[b], strict=True)
                  for u in row[: len(g)]]  # fmt: skip
        replicates.append(np.mean(values))
    expected = inference.percentile_interval(replicates)
    assert (low, high) == (pytest.approx(expected[0]), pytest.approx(expected[1]))
    one = inference.hierarchical_mean([[1.0, 0.0, 1.0, 1.0]], seed=0, n_boot=300)
    assert one[1] < one[0] < one[2]  # one group: an interval from its values, not zero width
    with pytest.raises(ValueError, match="each with a value"):
        inference.hierarchical_mean([[1.0], []], seed=0)


def test_cheapest_column_when_one_column_is_cheapest_in_every_run():
    times = np.array([[9, 4, 7], [8, 3, 9], [9, 5, 6], [9, 2, 9.0]])
    censored = np.array([[1, 0, 0], [0, 0, 1], [1, 0, 0], [1, 0, 1]], dtype=bool)
    result = inference.cheapest_column(times, censored, 9, seed=0, n_boot=50)
    np.testing.assert_allclose(result.rmst, [8.75, 3.5, 7.75])  # common horizon: capped means
    assert result.best == 1
    np.testing.assert_array_equal(result.shares, [0, 1, 0])


def test_cheapest_column_shares_equal_a_loop_over_resampled_rows():
    rng = np.random.default_rng(6)
    times = rng.integers(1, 12, (25, 4)).astype(float) + np.array([3, 0, 0, 2])
    censored = times > 12
    times[censored] = 12
    result = inference.cheapest_column(times, censored, 12, seed=1, n_boot=300)
    indices = inference.generator(1).integers(0, 25, size=(300, 25))
    choices = [
        np.argmin([inference.restricted_mean(times[i, j], censored[i, j], 12) for j in range(4)])
        for i in indices
    ]
    np.testing.assert_allclose(result.shares, np.bincount(choices, minlength=4) / 300)
    assert result.best == int(np.argmin(result.rmst))
    assert 0 < result.shares[1] < 1 and result.shares.sum() == pytest.approx(1)


def test_cheapest_column_ties_choose_nothing():
    # every run censored at the horizon: each column's restricted mean is the horizon itself
    times, censored = np.full((6, 3), 9.0), np.ones((6, 3), dtype=bool)
    result = inference.cheapest_column(times, censored, 9, seed=0, n_boot=50)
    assert result.best is None and result.undetermined == 1.0
    np.testing.assert_array_equal(result.shares, [0, 0, 0])
    # two columns equal, the third dearer: still undetermined, in every replicate
    equal = np.array([[2.0, 2.0, 5.0], [3.0, 3.0, 6.0], [4.0, 4.0, 7.0]])
    result = inference.cheapest_column(equal, np.zeros((3, 3), bool), 7, seed=0, n_boot=50)
    assert (result.best, result.undetermined) == (None, 1.0)


def test_cheapest_column_refuses_bad_input():
    with pytest.raises(ValueError, match="one, nonempty shape"):
        inference.cheapest_column(np.ones((3, 2)), np.zeros((3, 3), bool), 5, seed=0)
    with pytest.raises(ValueError, match=r"column 1: time\[2\] = nan"):
        inference.cheapest_column([[1, 1], [2, 2], [3, np.nan]], np.zeros((3, 2), bool), 3, seed=0)
    with pytest.raises(ValueError, match="n_boot = 0"):
        inference.cheapest_column(np.ones((3, 2)), np.zeros((3, 2), bool), 1, seed=0, n_boot=0)


# --- trend ---------------------------------------------------------------------------------------


def test_page_trend_hand_computed():
    # ranks [3, 2, 1] and [3, 1, 2], predicted [3, 2, 1]: L = 3·6 + 2·3 + 1·3 = 27; of the 36
    # equally likely pairs of row orders, 5 reach L ≥ 27 (row scores 14, 13, 13, 11, 11, 10)
    result = inference.page_trend([[30, 20, 10], [30, 10, 20]])
    assert result == inference.TrendTest("decreasing", 27.0, 5 / 36, "exact", rows=2, tied_rows=0)
    assert inference.page_trend([[30, 20, 10], [30, 10, 20]], "increasing").statistic == 21.0


@pytest.mark.parametrize("shape", [(6, 4), (30, 4)])
def test_page_trend_agrees_with_scipy_on_untied_data(shape):
    rng = np.random.default_rng(8)
    matrix = rng.random(shape) - 0.2 * np.arange(shape[1])
    decreasing = inference.page_trend(matrix)
    expected = scipy_stats.page_trend_test(matrix[:, ::-1])  # rising when read backwards
    assert decreasing.statistic == expected.statistic
    assert decreasing.p_value == pytest.approx(expected.pvalue, rel=1e-12)
    assert decreasing.method == expected.method == ("exact" if shape[0] == 6 else "asymptotic")
    increasing = inference.page_trend(matrix, "increasing")
    assert increasing.p_value == pytest.approx(scipy_stats.page_trend_test(matrix).pvalue)
    assert decreasing.p_value < 0.05 < increasing.p_value


def test_page_trend_censored_runs_rank_last_and_tied_rows_are_left_out():
    matrix = np.array([[9.0, np.inf, 4.0], [np.inf, 5.0, 3.0], [7.0, 6.0, 2.0], [8.0, 3.0, 1.0]])
    finite = np.where(np.isinf(matrix), 1e9, matrix)
    expected = scipy_stats.page_trend_test(finite[:, ::-1])
    result = inference.page_trend(matrix)
    assert (result.statistic, result.p_value) == (expected.statistic, expected.pvalue)
    with_tied = inference.page_trend(np.vstack([matrix, [np.inf] * 3, [5.0] * 3]))
    assert (with_tied.statistic, with_tied.p_value) == (result.statistic, result.p_value)
    assert (with_tied.rows, with_tied.tied_rows) == (4, 2)


def test_page_trend_ties_get_mean_ranks():
    # row 1 ranks [2.5, 2.5, 1]: L = 3·(3 + 2.5) + 2·(2 + 2.5) + 1·(1 + 1) = 27.5
    assert inference.page_trend([[30, 20, 10], [np.inf, np.inf, 5]]).statistic == 27.5


def test_censored_ranks_are_mean_ranks_that_leave_unorderable_pairs_tied():
    times = np.array([[3.0, 2.0, 9.0], [5.0, 1.0, 2.0], [4.0, 4.0, 1.0]])
    censored = np.array([[0, 0, 1], [1, 0, 1], [0, 0, 0]], dtype=bool)
    ranks = inference.censored_ranks(times, censored)
    # row 0: the run censored at 9 is after both others: ordinary ranks
    # row 1: censored at 5 is after the 1 but cannot be ordered against the one censored at 2,
    #   which is itself after the 1: ranks 2 + ½(1 + 0), 2 − ½·2, 2 + ½(1 + 0)
    # row 2: no censoring, a tie: mean ranks
    np.testing.assert_array_equal(ranks, [[2, 1, 3], [2.5, 1, 2.5], [2.5, 2.5, 1]])
    plain = np.array([[3.0, 2.0, 1.0], [1.0, 3.0, 2.0]])
    np.testing.assert_array_equal(
        inference.censored_ranks(plain, np.zeros((2, 3), bool)), scipy_stats.rankdata(plain, axis=1)
    )


def test_page_trend_with_censoring_uses_the_censoring_aware_ranks():
    times = np.array([[30.0, 20.0, 5.0], [30.0, 20.0, 5.0], [25.0, 10.0, 40.0]])
    censored = np.array([[0, 0, 1], [0, 0, 1], [0, 0, 0]], dtype=bool)
    # rows 0 and 1: censored at 5, below both observed times: only 30 vs 20 is ordered
    result = inference.page_trend(times, "decreasing", censored)
    expected = scipy_stats.page_trend_test(
        [[2.5, 1.5, 2], [2.5, 1.5, 2], [2, 1, 3]], ranked=True, predicted_ranks=[3, 2, 1]
    )
    assert (result.statistic, result.p_value) == (expected.statistic, expected.pvalue)
    everywhere = np.ones_like(censored)
    assert inference.page_trend(times, "decreasing", everywhere).method == "none"


def page_exact(matrix: np.ndarray) -> tuple[float, float]:
    """Reference: Page's L with predicted ranks k … 1 and its exact one-sided p-value, by
    enumerating every assignment of each row's ranks (untied rows)."""
    rows, k = matrix.shape
    weights = np.arange(k, 0, -1)
    ranks = np.argsort(np.argsort(matrix, axis=1), axis=1) + 1
    observed = float(np.sum(ranks * weights))
    row_scores = [float(np.dot(p, weights)) for p in itertools.permutations(range(1, k + 1))]
    counts = Counter(row_scores)
    distribution = Counter({0.0: 1})
    for _ in range(rows):
        step = Counter()
        for total, ways in distribution.items():
            for score, n in counts.items():
                step[total + score] += ways * n
        distribution = step
    tail = sum(n for total, n in distribution.items() if total >= observed - 1e-9)
    return observed, tail / math.factorial(k) ** rows


@pytest.mark.parametrize(("rows", "k", "seed"), [(3, 3, 0), (4, 4, 1), (5, 3, 2), (2, 5, 3)])
def test_page_trend_equals_exact_enumeration(rows, k, seed):
    matrix = np.random.default_rng(seed).random((rows, k)) - 0.3 * np.arange(k)
    statistic, p_value = page_exact(matrix)
    result = inference.page_trend(matrix)
    assert result.statistic == statistic
    assert result.p_value == pytest.approx(p_value, rel=1e-12)


def test_page_trend_without_informative_rows_has_no_evidence():
    result = inference.page_trend([[np.inf] * 3, [2.0, 2.0, 2.0], [3.0, 2.0, 1.0]])
    assert np.isnan(result.statistic)
    assert (result.p_value, result.method, result.rows, result.tied_rows) == (1.0, "none", 1, 2)


@pytest.mark.parametrize(
    ("matrix", "alternative", "message"),
    [
        ([[1.0, 2.0], [2.0, 1.0]], "decreasing", "≥ 3 sweep values"),
        ([[1.0, np.nan, 2.0], [2.0, 1.0, 0.0]], "decreasing", "NaN or -inf"),
        ([[1.0, -np.inf, 2.0], [2.0, 1.0, 0.0]], "decreasing", "NaN or -inf"),
        ([[1.0, 2.0, 3.0], [2.0, 1.0, 0.0]], "down", "alternative = 'down'"),
    ],
)
def test_page_trend_refuses_bad_input(matrix, alternative, message):
    with pytest.raises(ValueError, match=message):
        inference.page_trend(matrix, alternative)


# --- multiplicity and verdicts -----------------------------------------------------------------


def test_holm_hand_computed():
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04 -> running max
    np.testing.assert_allclose(inference.holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])
    np.testing.assert_allclose(inference.holm([0.6, 0.5]), [1.0, 1.0])  # capped at 1
    np.testing.assert_allclose(inference.holm([0.02, 0.02]), [0.04, 0.04])
    assert inference.holm([]).shape == (0,)


def test_holm_agrees_with_statsmodels():
    p = np.random.default_rng(23).random(60) ** 4
    np.testing.assert_allclose(inference.holm(p), multipletests(p, method="holm")[1], rtol=1e-12)


def test_sign_test_agrees_with_statsmodels():
    for wins, losses in ((8, 2), (30, 12), (3, 9), (50, 50)):
        # statsmodels' sign test is two-sided, on the values' signs about 0
        _, p = sm_sign_test(np.array([1.0] * wins + [-1.0] * losses), 0)
        assert inference.sign_test(wins, losses, "two-sided").p_value == pytest.approx(p)


def test_sign_tests_are_scipys_binomial_test_and_kept_per_count():
    inference._binomial_p.cache_clear()
    for wins, losses in itertools.product(range(0, 13, 3), range(1, 13, 4)):
        for alternative in ("greater", "less", "two-sided"):
            expected = scipy_stats.binomtest(wins, wins + losses, 0.5, alternative=alternative)
            found = inference.sign_test(np.int64(wins), losses, alternative)
            assert found.p_value == float(expected.pvalue)
            assert (found.wins, found.losses, found.statistic) == (
                wins,
                losses,
                wins / (wins + losses),
            )
    asked = inference._binomial_p.cache_info()
    inference.sign_test(3, 5, "less")
    assert inference._binomial_p.cache_info().hits == asked.hits + 1
    with pytest.raises(TypeError):
        inference.sign_test(2.5, 1)  # counts are whole, as scipy's test has them


def test_holm_is_monotone_in_the_raw_order_and_never_below_raw():
    p = np.random.default_rng(9).random(40) ** 3
    adjusted = inference.holm(p)
    order = np.argsort(p)
    assert np.all(np.diff(adjusted[order]) >= 0)
    assert np.all(adjusted >= p)
    assert np.all(adjusted <= 1)


@pytest.mark.parametrize("p", [[0.2, 1.5], [np.nan], [[0.1]]])
def test_holm_refuses_what_is_not_p_values(p):
    with pytest.raises(ValueError, match="p_values must be"):
        inference.holm(p)


def test_verdict_each_branch():
    assert inference.verdict(0.01, 0.99) == REPRODUCED
    assert inference.verdict(0.05, 0.95) == REPRODUCED  # at α exactly
    assert inference.verdict(0.97, 0.03) == CONTRADICTED
    assert inference.verdict(0.3, 0.7) == INCONCLUSIVE
    assert inference.verdict(0.01, 0.99, alpha=0.005) == INCONCLUSIVE


def test_verdict_refuses_bad_input():
    with pytest.raises(ValueError, match="both ≤ α"):
        inference.verdict(0.01, 0.02)
    with pytest.raises(ValueError, match=r"must lie in \[0, 1\]"):
        inference.verdict(np.nan, 0.5)
    with pytest.raises(ValueError, match=r"alpha = 0\.5"):
        inference.verdict(0.01, 0.99, alpha=0.5)


def test_verdicts_correct_all_one_sided_hypotheses_together():
    table = inference.verdicts([0.001, 0.5, 0.9], [0.999, 0.5, 0.01])
    # the six sorted: 0.001·6 = 0.006, 0.01·5 = 0.05, 0.5·4 -> 1, then 1
    np.testing.assert_allclose(table["p_supports_holm"], [0.006, 1, 1])
    np.testing.assert_allclose(table["p_opposes_holm"], [1, 1, 0.05])
    assert list(table["verdict"]) == [REPRODUCED, INCONCLUSIVE, CONTRADICTED]
    assert list(table["p_supports"]) == [0.001, 0.5, 0.9]
    # uncorrected, 0.02 would be reproduced; among six hypotheses it is not
    assert inference.verdicts([0.02, 0.5, 0.5], [0.98, 0.5, 0.5])["verdict"][0] == INCONCLUSIVE
    with pytest.raises(ValueError, match="1-D of one length"):
        inference.verdicts([0.1, 0.2], [0.9])
