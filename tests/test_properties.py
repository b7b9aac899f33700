"""The property suite (prr_dyn.model.properties) on 200 random consistent states of
each closed chain, and on two serial robots, where the reduced model must
equal the tree model.

The bounds are this test's own (``BOUNDS`` below, each with its reason), not
the library's ``properties.THRESHOLDS``: loosening the library must not
loosen the test. Values measured with ``properties.run(mech, samples=200,
seed=1)`` (P-R-R / five-bar) and ``samples=20, seed=2`` (UR5 / Panda) are
quoted beside each bound.
"""
from __future__ import annotations

import numpy as np
import pytest

from prr_dyn.model import properties

N_STATES = 200

#: name → upper bound of the residual (dimensionless unless stated).
BOUNDS = {
    # ‖H − Hᵀ‖/‖H‖ of H = TᵀMT in float64: each entry is a sum of O(nv²)
    # products, so a few ulps (measured ≤ 1.9e-16); 1e-13 is ~500 ulps, while
    # a T or M mixed up with its transpose gives O(1e-2) or more.
    "max_symmetry_residual_H": 1e-13,
    # ‖S + Sᵀ‖/(‖Ḣ‖ + 2‖C‖), Ḣ Richardson-extrapolated: truncation ~δ⁴ and
    # round-off ≈ ε_closure/δ with δ = 1e-3 (measured ≤ 1.4e-9 on the
    # P-R-R, ≤ 7.6e-12 elsewhere); 1e-8 leaves a factor 7, a wrong C gives O(1)
    # (test_wrong_coriolis_is_detected).
    "max_skew_residual": 1e-8,
    # Ṫ: same Richardson budget as the skew check (measured ≤ 6.9e-10).
    "max_Tdot_residual": 1e-8,
    # Ṁ against C_tree + C_treeᵀ: no closure in M's own derivative beyond the
    # path's, Richardson error only (measured ≤ 1.3e-11 on the UR5); 1e-10
    # leaves a factor 8.
    "max_Mdot_residual": 1e-10,
    # H⁻¹(τ − Cq̇ − G) against pin.constraintDynamics (proximal, μ = 1e-12):
    # two O(nv³) factorizations of matrices with condition ≲ 1e4 plus the
    # regularization's O(μ) bias, ~1e-12 (measured ≤ 8.6e-15); 1e-10.
    "max_forward_dynamics_residual": 1e-10,
    # max |Φ(q)| (m, rad): Newton stops at 1e-14 m per metre of mechanism
    # (measured ≤ 8.9e-15); 1e-13 is ten such tolerances.
    "max_closure_residual": 1e-13,
    # ‖K T q̇_a‖/(‖K‖‖v‖): round-off of the least-squares solve for T,
    # eps × cond(K_p) (≲ 1e3) ~ 1e-13 (measured ≤ 2.8e-16); 1e-12.
    "max_velocity_constraint_residual": 1e-12,
}
#: λ_min(H) must be > 0 (kg or kg·m²): a mass matrix is positive definite.
#: Measured ≥ 2.6e-3 (five-bar, kg·m²).
MIN_EIG_H = 0.0
#: Observed order of the plain central-difference skew residual at h = 1e-2,
#: 5e-3, 2.5e-3 s: 2 for a skew Ḣ − 2C (truncation only). The next term of
#: the error is relatively O((ω h)²) ≤ (2 rad/s · 1e-2 s)² = 4e-4, which
#: moves the order by ~1e-3 (measured 1.99990 … 2.0044); 2 ± 0.1.
FD_ORDER = (1.9, 2.1)


def check(values: dict) -> dict:
    """name → (value, bound, holds) for every bound above."""
    out = {k: (values[k], b, values[k] <= b) for k, b in BOUNDS.items()}
    out["min_eig_H"] = (values["min_eig_H"], MIN_EIG_H, values["min_eig_H"] > MIN_EIG_H)
    lo, hi = values["skew_fd_order_range"]
    out["skew_fd_order"] = ((lo, hi), FD_ORDER, FD_ORDER[0] <= lo and hi <= FD_ORDER[1])
    return out


def test_bounds_cover_every_library_check():
    """Every check the library reports has a bound here (a new check cannot
    pass unnoticed)."""
    assert set(BOUNDS) | {"min_eig_H", "skew_fd_order"} == set(properties.THRESHOLDS)


@pytest.fixture(scope="module", params=["prr", "five_bar"])
def report(request):
    import prr_dyn
    return properties.run(prr_dyn.load(request.param), samples=N_STATES, seed=1)


@pytest.mark.parametrize("name", list(BOUNDS) + ["min_eig_H", "skew_fd_order"])
def test_property_holds(report, name):
    """Each residual within this test's bound; the plain central-difference
    skew residual falls as h² at every sample (the exact Ḣ − 2C is skew,
    what is left is the O(h²) truncation)."""
    assert report.samples == N_STATES
    value, bound, holds = check(report.values)[name]
    assert holds, (name, value, bound)


def test_wrong_coriolis_is_detected(five_bar):
    """The skew check can fail: with C replaced by C_tree-free TᵀMṪ only
    (a plausible mistake) the residual is O(1), far above 1e-8."""
    state = properties.sample_states(five_bar, 1, seed=3)[0][0]
    Hdot = properties.richardson(lambda t: properties.along(state, t).H, properties.richardson_step(state))
    wrong_C = state.T.T @ state.M @ state.Tdot
    assert properties.skew_residual(Hdot, wrong_C) > 1e-2
    assert properties.skew_residual(Hdot, state.C) < BOUNDS["max_skew_residual"]


def test_serial_robot_reduced_equals_tree(serial_robot):
    """Pinocchio back end (the per-mechanism default set to it): with T = I
    its reduced model is the tree's bit for bit (the compiled back end
    agrees with it to round-off, tests/test_backends.py)."""
    mech = serial_robot
    mech.backend = "pinocchio"
    states, rejected = properties.sample_states(mech, 20, seed=2)
    assert not rejected, rejected
    for s in states:
        np.testing.assert_array_equal(s.T, np.eye(mech.n))
        np.testing.assert_array_equal(s.Tdot, 0.0)
        np.testing.assert_allclose(s.H, s.M, rtol=0, atol=0)
        np.testing.assert_allclose(s.C, s.C_tree, rtol=0, atol=1e-15 * np.abs(s.C_tree).max())
        np.testing.assert_allclose(s.G, s.g_tree, rtol=0, atol=1e-15 * np.abs(s.g_tree).max())
    report = properties.run(mech, samples=20, seed=2)
    failed = {k: v for k, v in check(report.values).items() if not v[2]}
    assert not failed, failed


# The acceptance rule of skew_fd_order (properties.fd_order_holds) on
# synthetic H(t) = H0 + P f(t) with P symmetric, so that every number is known
# in closed form: Ḣ(0) = P f'(0), and C = Ḣ(0)/2 + W (W skew) is a correct
# Coriolis matrix (Ḣ − 2C = −2W is skew), C = −Ḣ(0)/2 + W a wrong-sign one.
_RNG = np.random.default_rng(0)
_A = _RNG.normal(size=(3, 3))
H0 = _A @ _A.T + 3 * np.eye(3)
P = _A + _A.T
W = np.array([[0.0, 1.0, -2.0], [-1.0, 0.0, 0.5], [2.0, -0.5, 0.0]])


def synthetic_order(f, C) -> tuple[float, tuple]:
    """(observed order, steps used) of the plain central differences of H0 + P f(t)."""
    def H_of(t):
        return H0 + P * f(t)
    steps, plain = properties.order_residuals(H_of, C)
    return properties.observed_order(plain), steps


def test_super_convergent_order_passes():
    """f = t + t³ + 0.92e4 t⁵: E(h) = P(h² + 0.92e4 h⁴), the h⁴ term 0.92 of the
    h² term at h₀ = 1e-2 s and of the same sign, so the observed order over
    1e-2 … 2.5e-3 s is 2 + ½ log₂(1.92/1.0575) = 2.43 (the WL16-like sample at
    seed 7 showed 2.45) while the derivative is correct. The relative
    residual at h₀ is ~2e-4, below ASYMPTOTIC_RESIDUAL, so the steps are
    not halved: this is the case the former bound [1.7, 2.3] failed."""
    def f(t):
        return t + t ** 3 + 0.92e4 * t ** 5
    order, steps = synthetic_order(f, P / 2 + W)
    assert steps == properties.ORDER_STEPS
    # the residual's scale ‖D(h)‖ + 2‖C‖ changes with h by ~2e-4 relative, which
    # moves the order by ~1e-4 (measured 4.5e-5): 1e-3
    assert order == pytest.approx(2 + 0.5 * np.log2(1.92 / (1 + 0.92 / 16)), abs=1e-3)
    assert order > 2.3
    assert properties.fd_order_holds(order)


@pytest.mark.parametrize("fast, rate", [(np.sin, 320.0), (np.sinh, 200.0)])
def test_fast_motion_is_measured_where_the_difference_is_asymptotic(fast, rate):
    """f = fast(ωt)/ω, f'(0) = 1, C = Ḣ/2 + 10 W (a Coriolis matrix with a
    large skew part, which dominates the residual's scale): at ωh₀ = 3.2
    (sin) the alternating higher-order terms oppose the h² term and the order
    over the fixed steps is 1.69, below MIN_FD_ORDER for a correct
    derivative; at ωh₀ = 2 (sinh, every term of one sign) it is above 2.
    Halving the steps while the differences at the two largest differ by
    more than ASYMPTOTIC_CHANGE brings both within 0.05 of 2 (the next
    term is (ωh)²/20 ≈ 0.05 relative at the largest step used)."""
    def f(t):
        return fast(rate * t) / rate
    C = P / 2 + 10 * W
    fixed = properties.observed_order(
        [properties.skew_residual(P * fast(rate * h) / (rate * h), C) for h in properties.ORDER_STEPS])
    order, steps = synthetic_order(f, C)
    assert steps[0] < properties.ORDER_STEPS[0]
    assert abs(order - 2) < 0.05, order
    assert properties.fd_order_holds(order)
    if fast is np.sin:
        assert not properties.fd_order_holds(fixed), fixed       # what the halving is for
    else:
        assert fixed > 2, fixed


@pytest.mark.parametrize("case", ["first order", "wrong sign", "wrong C"])
def test_wrong_derivative_fails_the_order(case):
    """The rule can fail. First order: f = t + 5 t|t| is odd but not smooth at
    0, D(h) = P(1 + 5h), E = 5hP, order 1 exactly. Wrong sign: C = −Ḣ/2 + W
    makes S + Sᵀ = 2(D + P) ≈ 4P at every step, order ≈ 0. Wrong C: C = Ḣ/2 +
    W + 1e-3 P leaves an h-independent defect 2e-3 P, which dominates the
    h² truncation of f = sin t at every step (≤ 1.7e-5 relative), order ≈ 0."""
    C, f = {"first order": (P / 2 + W, lambda t: t + 5 * t * abs(t)),
            "wrong sign": (-P / 2 + W, lambda t: t + t ** 3),
            "wrong C": (P / 2 + W + 1e-3 * P, np.sin)}[case]
    order, _ = synthetic_order(f, C)
    assert order < 1.05, order
    assert not properties.fd_order_holds(order)


def test_report_verdict_uses_the_smallest_sample_order():
    """Report.verdicts: the per-sample minimum decides, any maximum is accepted."""
    def verdict(lo, hi):
        report = properties.Report("synthetic", 2, 0, {"skew_fd_order": 2.0, "skew_fd_order_range": [lo, hi]},
                                   thresholds={"skew_fd_order": properties.MIN_FD_ORDER})
        return report.verdicts()["skew_fd_order"]
    assert verdict(1.9987, 2.4504)           # WL16-like at seed 7, 20 samples (fixed steps)
    assert not verdict(1.0, 2.0)             # one sample converging at first order
    assert not verdict(0.01, 2.0)            # one sample with an h-independent defect
