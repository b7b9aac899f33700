"""The combination LP (6.6) on the thesis's numbers (6.90)-(6.91) and its
infeasibility certificate."""
import numpy as np
import pytest

from prr_dyn.control.convex import lp
from prr_dyn.errors import InputValueError

PHI = np.array([[1.13, 1.52, 3.28], [0.193, 0.014, 0.204], [0.604, 2.01, 0.424]])
PSI = np.array([1.8, 0.14, 1.0])
NAMES = ("PPA", "ST", "R")
PRINTED_LAMBDA = np.array([0.4597, 0.3102, 0.2300])

#: The printed λ has 4 decimals (rounding ≤ 5e-5 per entry) and sums to
#: 0.9999 (docs/departures.md §6), so it can only be checked to 1e-4.
PRINTED_TOL = 1e-4
#: HiGHS's primal feasibility tolerance is 1e-7 (on the rows scaled by |Ψ|).
HIGHS_TOL = 1e-7


def test_thesis_lp_feasible_and_printed_lambda_satisfies_it():
    r = lp.solve(PHI, PSI, NAMES)
    assert r.feasible and r.min_slack >= 0
    assert np.all(PHI @ r.lam <= PSI * (1 + HIGHS_TOL))
    assert abs(r.lam.sum() - 1) < 1e-12 and np.all(r.lam >= 0)
    assert np.all(PHI @ PRINTED_LAMBDA <= PSI + PRINTED_TOL)
    assert abs(PRINTED_LAMBDA.sum() - 1) <= PRINTED_TOL
    assert np.all(PRINTED_LAMBDA >= 0)
    # row 2 (ST) is the tight one for the printed λ, as the thesis says
    slack = PSI - PHI @ PRINTED_LAMBDA
    assert np.argmin(slack / PSI) == 1


def test_lp_maximizes_the_smallest_relative_slack():
    r = lp.solve(PHI, PSI, NAMES)
    rel = (PSI - PHI @ r.lam) / PSI
    assert rel.min() == pytest.approx(r.min_slack, abs=HIGHS_TOL)
    # no other λ on a fine simplex grid does better (grid step 0.01)
    best = -np.inf
    for a in np.linspace(0, 1, 101):
        for b in np.linspace(0, 1 - a, max(int(round((1 - a) * 100)) + 1, 1)):
            lam = np.array([a, b, 1 - a - b])
            best = max(best, ((PSI - PHI @ lam) / PSI).min())
    assert best <= r.min_slack + HIGHS_TOL


def _check_certificate(r, Phi, Psi):
    y = r.certificate
    assert np.all(y >= 0)
    mu = -(Phi.T @ y).min()
    assert np.all(Phi.T @ y + mu >= -1e-12) and Psi @ y + mu < 0


def test_infeasible_single_spec_is_named():
    Psi = np.array([1.8, 0.01, 1.0])       # ST below every sample's value
    r = lp.solve(PHI, Psi, NAMES)
    assert not r.feasible
    assert r.conflict == ("ST",)
    _check_certificate(r, PHI, Psi)
    assert "ST" in r.message()


def test_infeasible_pair_is_named():
    # each bound alone is met by some sample, but ST and R conflict
    Psi = np.array([1.8, 0.05, 1.0])
    assert np.all(PHI.min(axis=1) <= Psi)
    r = lp.solve(PHI, Psi, NAMES)
    assert not r.feasible
    assert set(r.conflict) == {"ST", "R"}
    _check_certificate(r, PHI, Psi)


def test_condition_67_is_only_a_diagnostic():
    """(6.7) disagrees with the LP both ways on random 3×3 problems
    (docs/departures.md §6); the LP's answer is the one reported."""
    rng = np.random.default_rng(0)
    false_pos = false_neg = 0
    for _ in range(400):
        Phi = rng.uniform(0.1, 2.0, (3, 3))
        Psi = rng.uniform(0.3, 1.5, 3)
        r = lp.solve(Phi, Psi)
        claim = r.diagnostic_67["claims_feasible"]
        false_pos += claim and not r.feasible
        false_neg += (not claim) and r.feasible
    assert false_pos > 0 and false_neg > 0


def test_bad_input_is_typed():
    with pytest.raises(InputValueError):
        lp.solve(PHI, PSI[:2])
    with pytest.raises(InputValueError):
        lp.solve(PHI, [1.8, 0.0, 1.0])
    with pytest.raises(InputValueError):
        lp.solve(np.full((3, 3), np.nan), PSI)


def _two_sample_problem(b):
    """Two samples whose errors (one plant, one time sample) are (3, 1)
    and (−1, 1) and whose T* are the static gains 2 and −2: the
    combination's error is (4λ₁ − 1, 1) and its ‖T*‖∞ = |4λ₁ − 2|."""
    from prr_dyn.control.convex.statespace import DiscreteStateSpace
    errors = np.array([[[[3.0, 1.0]]], [[[-1.0, 1.0]]]])
    T = [DiscreteStateSpace.static([[2.0]], 1e-3), DiscreteStateSpace.static([[-2.0]], 1e-3)]
    return errors, T, np.full((1, 1), b), np.full((1, 1), "PPA", dtype=object)


def test_multimodel_lp_meets_what_jensen_cannot():
    """With bound 2 on ‖Δx‖ and 1 on R the exact constraints are
    ‖(4λ₁ − 1, 1)‖ ≤ 2 and |4λ₁ − 2| ≤ 1; the LP's maximin relative slack
    must be the largest of min(1 − ‖(4λ₁ − 1, 1)‖/2, 1 − |4λ₁ − 2|) over a
    fine grid of λ₁. Jensen's (6.6) rows (the samples' ‖Δxⱼ‖ and ‖T*ⱼ‖
    averaged) give R ≥ 2 for every λ: infeasible."""
    from prr_dyn.control.convex import multimodel
    errors, T, b, spec = _two_sample_problem(2.0)
    res = multimodel.solve(errors, T, b, spec, 1.0)
    lam1 = np.linspace(0, 1, 200001)
    exact = np.minimum(1 - np.hypot(4 * lam1 - 1, 1) / 2, 1 - np.abs(4 * lam1 - 2))
    assert res.feasible
    # cutting planes stop within CUT_TOL of the LP's bound; the grid is 5e-6 fine
    assert res.min_slack == pytest.approx(exact.max(), abs=1e-5)
    assert res.lam[0] == pytest.approx(lam1[np.argmax(exact)], abs=1e-4)
    jensen = lp.solve(np.array([[np.hypot(3, 1), np.hypot(1, 1)], [2.0, 2.0]]), np.array([2.0, 1.0]),
                      ("PPA", "R"))
    assert not jensen.feasible and "R" in jensen.conflict


def test_multimodel_lp_infeasibility_is_certified():
    """‖(4λ₁ − 1, 1)‖ ≥ 1 > 0.5 for every λ: the cut LP is infeasible and
    names PPA; bad shapes are refused (errors of another number of samples
    than the bounds', T* of another number of controllers; any number d >= 1
    of task rows is a shape: the positional task coordinates of a mechanism)."""
    from prr_dyn.control.convex import multimodel
    errors, T, b, spec = _two_sample_problem(0.5)
    res = multimodel.solve(errors, T, b, spec, 1.0)
    assert not res.feasible and res.lam is None and "PPA" in res.conflict
    with pytest.raises(InputValueError):
        multimodel.solve(errors[:, :, :-1, :], T, b, spec, 1.0)
    with pytest.raises(InputValueError):
        multimodel.solve(errors[..., :0], T, b, spec, 1.0)
    with pytest.raises(InputValueError):
        multimodel.solve(errors, T[:1], b, spec, 1.0)
