"""Means with Student-t intervals and paired claims (prr_dyn.simulation.statistics)."""
from __future__ import annotations

import numpy as np
import pytest

from prr_dyn.errors import InputValueError
from prr_dyn.simulation.statistics import VERDICTS, mean_ci, paired_claim, verdict


def test_interval_matches_the_printed_t_table():
    """x = 1..5: mean 3, s = √2.5; t_{0.975, 4} = 2.776 (printed t tables,
    3 decimals), so the half-width is 2.776 · √2.5 / √5 = 1.963 to the table's
    rounding (±5e-4 in t → ±3.6e-4 in the half-width)."""
    ci = mean_ci([1, 2, 3, 4, 5])
    assert ci.mean == 3.0 and ci.runs == 5
    assert ci.std == pytest.approx(np.sqrt(2.5), rel=1e-14)
    assert ci.half_width == pytest.approx(2.776 * np.sqrt(2.5) / np.sqrt(5), abs=4e-4)
    assert ci.low == pytest.approx(3 - ci.half_width, rel=1e-14)
    assert ci.high == pytest.approx(3 + ci.half_width, rel=1e-14)


def test_interval_covers_the_true_mean_95_percent_of_the_time():
    """2000 samples of 10 normal values: the 95 % interval covers the true
    mean in 95 % of them; binomial standard deviation √(0.95·0.05/2000) ≈
    0.0049, so ±0.016 is more than 3 of them (seeded: deterministic)."""
    rng = np.random.default_rng(3)
    hits = 0
    for _ in range(2000):
        ci = mean_ci(rng.normal(2.0, 0.7, size=10))
        hits += ci.low <= 2.0 <= ci.high
    assert abs(hits / 2000 - 0.95) < 0.016


@pytest.mark.parametrize("shift,expected", [(-0.5, "holds"), (0.5, "fails"), (0.0, "not distinguishable")])
def test_paired_claim_verdicts_on_constructed_data(shift, expected):
    """e_A = e_B + shift + small noise; e_B spreads 100 times more than the
    difference, so only the pairing can resolve the shift: with shift ±0.5
    and pair noise of σ = 0.05 the interval (half-width ≈ 0.018 for 30 pairs)
    is far from 0; with shift 0 the noise is made antisymmetric so the mean
    difference is exactly 0, inside any interval."""
    rng = np.random.default_rng(1)
    b = 10 + 5 * rng.normal(size=30)
    noise = 0.05 * rng.normal(size=15)
    noise = np.concatenate([noise, -noise])
    c = paired_claim("A beats B", b + shift + noise, b, metric="e", context="test")
    assert c.verdict == expected
    assert c.runs == 30
    assert c.ci95[0] < c.mean_difference < c.ci95[1]
    assert c.mean_difference == pytest.approx(shift, abs=1e-12)
    d = c.as_dict()
    assert set(d) >= {"claim", "verdict", "mean_difference", "ci95", "runs"}
    assert d["verdict"] in VERDICTS and len(d["ci95"]) == 2


def test_unpaired_comparison_would_not_resolve_what_pairing_does():
    """The same data as above: the interval of e_A alone is ±1.9 wide, so two
    separate intervals overlap; the paired one does not contain 0."""
    rng = np.random.default_rng(1)
    b = 10 + 5 * rng.normal(size=30)
    a = b - 0.5 + 0.05 * rng.normal(size=30)
    ia, ib = mean_ci(a), mean_ci(b)
    assert ia.high > ib.low and ib.high > ia.low          # overlapping
    assert paired_claim("A beats B", a, b).verdict == "holds"


def test_zero_variance_gives_a_point_interval():
    """Identical differences: s = 0, the interval is the point itself; the
    verdict follows its sign, and all-equal values are not distinguishable."""
    c = paired_claim("A beats B", [1.0, 2.0, 3.0], [2.0, 3.0, 4.0])
    assert c.ci95 == (-1.0, -1.0) and c.verdict == "holds"
    assert paired_claim("A beats B", [1.0, 1.0], [1.0, 1.0]).verdict == "not distinguishable"
    assert mean_ci([4.0, 4.0, 4.0]).half_width == 0.0


def test_verdict_boundaries():
    from prr_dyn.simulation.statistics import Interval
    assert verdict(Interval(-1.0, -2.0, -1e-300, 3, 1.0)) == "holds"
    assert verdict(Interval(-1.0, -2.0, 0.0, 3, 1.0)) == "not distinguishable"   # 0 is inside
    assert verdict(Interval(1.0, 0.0, 2.0, 3, 1.0)) == "not distinguishable"
    assert verdict(Interval(1.0, 1e-300, 2.0, 3, 1.0)) == "fails"


@pytest.mark.parametrize("args,match", [
    (([1.0],), "at least 2 runs, got 1"),
    (([],), "at least 2 runs, got 0"),
    (([1.0, np.nan, 2.0],), "value 1 is nan"),
    (([1.0, 2.0, np.inf],), "value 2 is inf"),
    (([[1.0, 2.0], [3.0, 4.0]],), "1-D"),
])
def test_mean_ci_refuses_what_it_cannot_judge(args, match):
    with pytest.raises(InputValueError, match=match):
        mean_ci(*args)


def test_mean_ci_refuses_a_bad_confidence():
    with pytest.raises(InputValueError, match="confidence"):
        mean_ci([1.0, 2.0], confidence=1.0)


def test_paired_claim_refuses_unpaired_runs_and_nan():
    with pytest.raises(InputValueError, match="not paired: A has 3, B has 2"):
        paired_claim("x beats y", [1, 2, 3], [1, 2])
    with pytest.raises(InputValueError, match="x beats y: B: value 0 is nan"):
        paired_claim("x beats y", [1, 2], [np.nan, 2])
