"""Claims judged with statistics: means with confidence intervals, paired comparisons.

A metric measured over N runs (noise seeds × plant variations) is reported
as its mean ± the half-width of the two-sided 95 % Student-t confidence
interval of the mean,

    x̄ ± t_{0.975, N−1} · s / √N        (s: the sample standard deviation),

(:func:`mean_ci`). A claim "A beats B" on a metric e (an error, smaller is
better) is judged on the paired differences d_i = e_A,i − e_B,i over the
*same* runs (same seed, same plant): the interval of the mean of d

* lies below 0 (upper end < 0): the claim **holds**;
* lies above 0 (lower end > 0): the claim **fails**;
* contains 0: the two are **not distinguishable** with these runs

(:func:`paired_claim`). Pairing removes what the runs share (the plant
draw, the noise sequence), so a difference far smaller than the spread of
either metric can still be resolved. The t interval assumes the mean of d
is about normal, which for N ≥ 30 holds for any d of finite variance
(central limit theorem); for fewer runs it is exact for normal d.

Every function refuses what it cannot judge with a
:class:`~prr_dyn.errors.InputValueError`: fewer than 2 runs (no spread),
NaN or inf among the values (naming the index), unpaired lengths.
Zero spread is accepted: the interval is the point x̄ itself (e.g. a
metric that no noise moves).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["Interval", "Claim", "VERDICTS", "mean_ci", "paired_claim", "verdict"]

#: The three verdicts of a claim "A beats B".
VERDICTS = ("holds", "fails", "not distinguishable")


@dataclass(frozen=True)
class Interval:
    """Mean and two-sided confidence interval [low, high] of the mean of
    ``runs`` values (same unit as the values); ``std``: their sample
    standard deviation; ``confidence``: e.g. 0.95."""
    mean: float
    low: float
    high: float
    runs: int
    std: float
    confidence: float = 0.95

    @property
    def half_width(self) -> float:
        return 0.5 * (self.high - self.low)

    def as_dict(self) -> dict:
        return {"mean": self.mean, "ci95": [self.low, self.high], "std": self.std, "runs": self.runs}


@dataclass(frozen=True)
class Claim:
    """A claim "A beats B" judged on paired differences: ``claim`` (its
    text), ``verdict`` (one of :data:`VERDICTS`), ``mean_difference``
    (mean of e_A − e_B, the metric's unit), ``ci95`` ([low, high] of that
    mean), ``runs`` (the number of pairs), ``metric`` (what e is) and
    ``context`` (where: experiment, plant)."""
    claim: str
    verdict: str
    mean_difference: float
    ci95: tuple
    runs: int
    metric: str = ""
    context: str = ""

    def as_dict(self) -> dict:
        return {"claim": self.claim, "verdict": self.verdict, "mean_difference": self.mean_difference,
                "ci95": [float(self.ci95[0]), float(self.ci95[1])], "runs": self.runs,
                "metric": self.metric, "context": self.context}


def _values(values, name: str) -> np.ndarray:
    a = np.asarray(values, float)
    if a.ndim != 1:
        raise InputValueError(f"{name}: expected a 1-D list of values, got shape {a.shape}")
    if a.size < 2:
        raise InputValueError(f"{name}: a confidence interval needs at least 2 runs, got {a.size}")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputValueError(f"{name}: value {i} is {a[i]} (NaN or inf): a failed run cannot be averaged")
    return a


def mean_ci(values, confidence: float = 0.95, name: str = "values") -> Interval:
    """Mean and Student-t confidence interval of the mean of ``values``
    (module docstring). ``name`` labels the values in error messages."""
    from scipy import stats
    if not (0 < confidence < 1):
        raise InputValueError(f"confidence must be in (0, 1), got {confidence!r}")
    a = _values(values, name)
    n = a.size
    mean = float(a.mean())
    std = float(a.std(ddof=1))
    h = float(stats.t.ppf(0.5 + confidence / 2, n - 1)) * std / np.sqrt(n)
    return Interval(mean, mean - h, mean + h, n, std, confidence)


def verdict(interval: Interval) -> str:
    """The verdict of "A beats B" from the interval of the mean of e_A − e_B."""
    if interval.high < 0:
        return VERDICTS[0]
    if interval.low > 0:
        return VERDICTS[1]
    return VERDICTS[2]


def paired_claim(claim: str, a, b, *, metric: str = "", context: str = "",
                 confidence: float = 0.95) -> Claim:
    """Judge ``claim`` ("A beats B": A's metric is smaller) on the values
    ``a`` and ``b`` of the metric over the same runs, pair by pair
    (module docstring)."""
    a = _values(a, f"{claim}: A")
    b = _values(b, f"{claim}: B")
    if a.shape != b.shape:
        raise InputValueError(f"{claim}: the runs are not paired: A has {a.size}, B has {b.size}")
    ci = mean_ci(a - b, confidence, name=f"{claim}: A − B")
    return Claim(claim, verdict(ci), ci.mean, (ci.low, ci.high), ci.runs, metric, context)
