"""The study's aggregate statistics against hand counts and scipy's independent formulas."""

import math

import numpy as np
import pytest
import scipy.stats

from delta_pin.study.statistics import (
    Strata,
    beats,
    iqm,
    iqm_interval,
    performance_profile,
    probability_of_improvement,
    study_statistics,
)


def _records(errors: dict[str, list[list[float]]]) -> list[dict]:
    """Records of a study whose controller c ran errors[c][k] in cell k (None: stopped)."""
    out = []
    for controller, cells in errors.items():
        for k, runs in enumerate(cells):
            for value in runs:
                out.append({"task": {"kind": "mass", "level_index": k, "controller": controller},
                            "error": "stopped" if value is None else None,
                            "metrics": None if value is None else {"e": value}})
    return out


def test_the_iqm_is_the_mean_of_the_middle_half():
    assert iqm(np.arange(1.0, 9.0)) == pytest.approx((3 + 4 + 5 + 6) / 4)
    assert iqm([1.0, 2.0, 3.0, math.inf]) == pytest.approx(2.5)  # a stopped run is trimmed
    assert iqm([1.0, math.inf, math.inf, math.inf]) == math.inf


def test_the_probability_of_improvement_is_mann_whitneys_u_over_n_m():
    rng = np.random.default_rng(3)
    x, y = rng.integers(0, 6, 9).astype(float), rng.integers(0, 6, 7).astype(float)  # ties
    u_greater = scipy.stats.mannwhitneyu(x, y).statistic  # pairs with x > y, ties halved
    assert beats(x, y) == pytest.approx(1.0 - u_greater / (len(x) * len(y)))
    assert beats(np.array([1.0, 3.0]), np.array([2.0, 3.0])) == pytest.approx(2.5 / 4)
    assert beats(np.array([math.inf]), np.array([5.0])) == 0.0


def test_each_cell_keeps_its_weight_in_the_bootstrap():
    """Cells of constant runs: a stratified resample is always the same pooled set, so the
    interval is the estimate; a pooled bootstrap would mix the two cells' shares."""
    strata = Strata.from_records(_records({"a": [[1.0] * 5, [100.0] * 5]}), "e")
    interval = iqm_interval(strata, "a")
    assert interval.low == interval.estimate == interval.high == pytest.approx(
        iqm([1.0] * 5 + [100.0] * 5))


def test_a_cell_of_one_run_has_no_interval():
    strata = Strata.from_records(_records({"a": [[1.0, 2.0], [3.0]]}), "e")
    assert math.isnan(iqm_interval(strata, "a").low)


def test_the_interval_covers_the_estimate_and_narrows_with_more_runs():
    rng = np.random.default_rng(0)
    widths = []
    for n in (4, 64):
        cells = [list(rng.normal(2.0 + k, 0.5, n)) for k in range(3)]
        strata = Strata.from_records(_records({"a": cells}), "e")
        i = iqm_interval(strata, "a")
        assert i.low <= i.estimate <= i.high
        widths.append(i.high - i.low)
    assert widths[1] < widths[0] / 2  # about 1 / sqrt(n): 4x fewer at 16x the runs


def test_profiles_count_runs_and_pairs_are_complementary():
    records = _records({"a": [[1.0, 2.0], [4.0, None]], "b": [[1.5, 3.0], [2.0, 2.5]]})
    stats = study_statistics(records, "e", ("a", "b"))
    strata = Strata.from_records(records, "e")
    for tau in (0.5, 1.0, 2.0, 3.9, 4.0, 10.0):
        assert performance_profile(strata, "a", np.array([tau]))[0] == sum(
            v is not None and v <= tau for v in (1.0, 2.0, 4.0, None)) / 4
    ab, ba = stats.improvement[("a", "b")], stats.improvement[("b", "a")]
    assert ab.estimate + ba.estimate == pytest.approx(1.0)
    # cell 0: a beats b in 3 of 4 pairs; cell 1: never (4 > 2, 2.5; inf > both)
    assert ab.estimate == pytest.approx((3 / 4 + 0.0) / 2)
    assert probability_of_improvement(strata, "a", "b").estimate == ab.estimate
