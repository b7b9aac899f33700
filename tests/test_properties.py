"""The property suite (prr_dyn.model.properties) on 200 random consistent states of
each closed chain, and on two serial robots, where the reduced model must
equal the tree model. Thresholds and their reasons: properties.THRESHOLDS."""
from __future__ import annotations

import numpy as np
import pytest

from prr_dyn.model import properties
from conftest import load_serial

N_STATES = 200


@pytest.fixture(scope="module", params=["prr", "five_bar"])
def report(request):
    import prr_dyn
    return properties.run(prr_dyn.load(request.param), samples=N_STATES, seed=1)


@pytest.mark.parametrize("check", list(properties.THRESHOLDS))
def test_property_holds(report, check):
    assert report.samples == N_STATES
    assert report.verdicts()[check], (check, report.values[check], report.thresholds[check])


def test_skew_residual_is_truncation_error(report):
    """The plain central-difference residual falls as h² at every sample:
    the exact Ḣ − 2C is skew, what is left is the O(h²) truncation."""
    lo, hi = report.values["skew_fd_order_range"]
    assert 1.7 <= lo and hi <= 2.3


def test_wrong_coriolis_is_detected(five_bar):
    """The skew check can fail: with C replaced by C_tree-free TᵀMṪ only
    (a plausible mistake) the residual is O(1), far above 1e-8."""
    state = properties.sample_states(five_bar, 1, seed=3)[0][0]
    Hdot = properties.richardson(lambda t: properties.along(state, t).H, properties.richardson_step(state))
    wrong_C = state.T.T @ state.M @ state.Tdot
    assert properties.skew_residual(Hdot, wrong_C) > 1e-2
    assert properties.skew_residual(Hdot, state.C) < properties.THRESHOLDS["max_skew_residual"]


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_serial_robot_reduced_equals_tree(name):
    """Pinocchio back end (the per-mechanism default set to it): with T = I
    its reduced model is the tree's bit for bit (the compiled back end
    agrees with it to round-off, tests/test_backends.py)."""
    mech = load_serial(name)
    mech.backend = "pinocchio"
    states, rejected = properties.sample_states(mech, 20, seed=2)
    assert rejected == 0
    for s in states:
        np.testing.assert_array_equal(s.T, np.eye(mech.n))
        np.testing.assert_array_equal(s.Tdot, 0.0)
        np.testing.assert_allclose(s.H, s.M, rtol=0, atol=0)
        np.testing.assert_allclose(s.C, s.C_tree, rtol=0, atol=1e-15 * np.abs(s.C_tree).max())
        np.testing.assert_allclose(s.G, s.g_tree, rtol=0, atol=1e-15 * np.abs(s.g_tree).max())
    report = properties.run(mech, samples=20, seed=2)
    assert report.passed, report.as_dict()
