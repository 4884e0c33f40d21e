"""twin.core.spread: the t interval of a mean and the paired t interval of a difference
(issue 25 item 3), checked against scipy.stats on known data."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from twin.core.spread import paired_difference, paired_ratio, spread, t_interval, verdict

# float64 sums of a few values: equal to scipy's to a few ulp of the figures (~1e-2)
RTOL = 1e-12


def test_t_interval_is_scipys_student_t_interval() -> None:
    x = np.array([12.1, 9.8, 14.3, 11.0, 10.4, 13.9, 8.7, 12.6])
    lo, hi = stats.t.interval(0.95, x.size - 1, loc=x.mean(), scale=stats.sem(x))
    np.testing.assert_allclose(t_interval(x), (lo, hi), rtol=RTOL)
    s = spread(list(x))
    assert s.ci95 is not None and s.ci95[0] < s.mean < s.ci95[1]  # type: ignore[operator]
    np.testing.assert_allclose(s.mean, x.mean(), rtol=RTOL)


def test_spread_leaves_out_missing_values_and_needs_two() -> None:
    s = spread([1.0, None, 3.0, float("nan")])
    assert s.values == (1.0, None, 3.0, None) and s.n == 2
    np.testing.assert_allclose(s.mean, 2.0, rtol=RTOL)
    np.testing.assert_allclose(s.ci95, t_interval([1.0, 3.0]), rtol=RTOL)
    one = spread([4.0])
    assert one.mean == 4.0 and one.ci95 is None
    assert spread([None]).mean is None
    assert spread([1.0, 2.0]).as_dict() == {"values": [1.0, 2.0], "mean": 1.5,
                                           "ci95": list(t_interval([1.0, 2.0]) or [])}


def test_paired_interval_is_scipys_ttest_rel_interval() -> None:
    rng = np.random.default_rng(3)
    survey = rng.normal(20.0, 8.0, 10)  # shared by the pair: cancels in the difference
    base = survey + rng.normal(0.0, 0.5, 10)
    cand = survey + 1.0 + rng.normal(0.0, 0.5, 10)
    d = paired_difference(list(base), list(cand))
    assert d is not None and d.n == 10
    ci = stats.ttest_rel(cand, base).confidence_interval(0.95)
    np.testing.assert_allclose(d.ci95, (ci.low, ci.high), rtol=RTOL)
    np.testing.assert_allclose(d.diff_mean, np.mean(cand - base), rtol=RTOL)
    # the unpaired interval would not resolve the shift (survey spread 8 >> shift 1)
    assert verdict(d, higher_is_better=False) == "worse"
    assert verdict(d, higher_is_better=True) == "better"
    assert verdict(d, higher_is_better=False, threshold=5.0) == "no change"


def test_paired_difference_drops_incomplete_pairs() -> None:
    d = paired_difference([1.0, None, 3.0, 4.0], [1.5, 2.0, None, 4.5])
    assert d is not None and d.n == 2
    np.testing.assert_allclose(d.ci95, (0.5, 0.5), rtol=RTOL)  # no spread in the difference
    assert verdict(d, higher_is_better=False) == "worse"
    assert paired_difference([None], [1.0]) is None
    with pytest.raises(ValueError):
        paired_difference([1.0], [1.0, 2.0])


def test_identical_draws_are_no_change() -> None:
    x = [0.012, 0.031, 0.007]
    d = paired_difference(x, x)
    assert d is not None and d.ci95 == (0.0, 0.0)
    assert verdict(d, higher_is_better=False) == "no change"
    assert verdict(d, higher_is_better=True) == "no change"


def test_paired_ratio_is_scipys_interval_on_logs() -> None:
    # three draws' mean station errors [mm] as the survey's luck spreads them (the optimized
    # map of `twin compare --runs 3 --fast --samples 720 --scan-rate 10`, seeds 0-2)
    base = np.array([30.8, 3.1, 3.4])
    cand = 4.0 * base * np.array([1.02, 0.97, 1.01])  # a survey four times as noisy
    got = paired_ratio(list(base), list(cand))
    assert got is not None
    ci = stats.ttest_rel(np.log(cand), np.log(base)).confidence_interval(0.95)
    np.testing.assert_allclose(got[1], np.exp([ci.low, ci.high]), rtol=RTOL)
    np.testing.assert_allclose(got[0], np.exp(np.mean(np.log(cand / base))), rtol=RTOL)
    d = paired_difference(list(base), list(cand))
    assert d is not None
    # the differences spread with the base (the survey): their interval does not resolve the
    # change on these draws, the ratio's does
    assert verdict(d, higher_is_better=False) == "no change"
    assert verdict(d, higher_is_better=False, ratio_ci=got[1]) == "worse"
    assert verdict(d, higher_is_better=False, threshold=1e3, ratio_ci=got[1]) == "no change"
    assert paired_ratio([1.0, 0.0], [1.0, 1.0]) is None  # not a scale figure
