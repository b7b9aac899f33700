"""Discrete-time state space, discrete H∞ norm and the 1 kHz plant of the
loop that runs (control/convex/statespace.py, hinf.py, sampled.py)."""
import numpy as np
import pytest

from prr_dyn.control.convex import sampled
from prr_dyn.control.convex.hinf import hinf_norm
from prr_dyn.control.convex.statespace import DiscreteStateSpace, StateSpace, lft, parallel
from prr_dyn.errors import InputValueError

DT = 1e-3
#: Requested relative accuracy of the norm; the true norm lies in
#: [value, value (1 + 2 tol)] (the algorithm's certificate).
TOL = 1e-10


@pytest.mark.parametrize("a", [0.99, 0.5, -0.3, -0.95])
def test_first_order_norm_is_known(a):
    """‖b/(z − a)‖∞ = |b|/(1 − |a|), at θ = 0 (a > 0) or at Nyquist (a < 0)."""
    G = DiscreteStateSpace([[a]], [[1.0]], [[-2.5]], [[0.0]], DT)
    h = hinf_norm(G, tol=TOL)
    exact = 2.5 / (1 - abs(a))
    assert h.value <= exact * (1 + 1e-12) and exact <= h.upper * (1 + 1e-12)
    assert h.value == pytest.approx(exact, rel=2 * TOL)
    assert h.frequency == pytest.approx(0.0 if a > 0 else np.pi / DT, abs=1e-6 / DT)


def test_zoh_resonance_matches_the_continuous_peak_at_low_frequency():
    """The ZOH image of a lightly damped 5 rad/s resonance at 1 kHz has the
    continuous peak 1/(2ζ√(1−ζ²)) to O((ωΔt)) = 0.5 % (ZOH's half-sample delay
    does not change magnitudes; the frequency warping is O((ωΔt)²))."""
    w0, z = 5.0, 0.05
    G = StateSpace([[0, 1], [-w0 ** 2, -2 * z * w0]], [[0], [w0 ** 2]], [[1, 0]], [[0]])
    h = hinf_norm(G.discretize(DT, "zoh"), tol=TOL)
    assert h.value == pytest.approx(1 / (2 * z * np.sqrt(1 - z * z)), rel=5e-3)
    assert h.frequency == pytest.approx(w0 * np.sqrt(1 - 2 * z * z), rel=5e-3)


@pytest.mark.parametrize("seed", [0, 1])
def test_random_system_against_a_fine_unit_circle_grid(seed):
    """A dense grid of 20 001 points on the unit circle is a lower bound of
    the norm; the certified bracket [value, upper] must contain its maximum
    (upper ≥ grid max) and value must be at least the grid max / (1 + 2 tol)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((6, 6))
    A *= 0.97 / np.abs(np.linalg.eigvals(A)).max()
    G = DiscreteStateSpace(A, rng.standard_normal((6, 2)), rng.standard_normal((3, 6)),
                           rng.standard_normal((3, 2)), DT)
    h = hinf_norm(G, tol=TOL)
    grid = np.linalg.svd(G.freqresp(np.linspace(0, np.pi / DT, 20001)), compute_uv=False).max()
    assert grid <= h.upper * (1 + 1e-12)
    assert h.value >= grid / (1 + 2 * TOL)


def test_bilinear_equivalent_maps_the_unit_circle_to_the_imaginary_axis():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((4, 4))
    A *= 0.9 / np.abs(np.linalg.eigvals(A)).max()
    G = DiscreteStateSpace(A, rng.standard_normal((4, 2)), rng.standard_normal((2, 4)),
                           rng.standard_normal((2, 2)), DT)
    Gc = G.bilinear_equivalent()
    assert Gc.is_stable()
    for th in (0.01, 0.7, 2.0, 3.1):
        Gz = G(np.exp(1j * th))
        # round-off of 4 × 4 solves with |A| < 1
        assert np.allclose(Gc(1j * np.tan(th / 2)), Gz, rtol=1e-10, atol=1e-12 * np.abs(Gz).max())


def test_unstable_discrete_system_is_refused():
    with pytest.raises(InputValueError):
        hinf_norm(DiscreteStateSpace([[1.01]], [[1.0]], [[1.0]], [[0.0]], DT))
    with pytest.raises(InputValueError):
        DiscreteStateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], -1.0)


def test_algebra_keeps_the_time_domain_and_refuses_mixing():
    G = DiscreteStateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], DT)
    K = DiscreteStateSpace.static([[-0.2]], DT)
    for S in (2.0 * G, G + G, G.sub([0], [0]), G.minreal(), lft(
            DiscreteStateSpace([[0.5]], [[1.0, 1.0]], [[1.0], [1.0]], np.zeros((2, 2)), DT), K, 1, 1)):
        assert isinstance(S, DiscreteStateSpace) and S.dt == DT
    with pytest.raises(InputValueError):
        parallel([G, StateSpace([[-1.0]], [[1.0]], [[1.0]], [[0.0]])])
    with pytest.raises(InputValueError):
        parallel([G, DiscreteStateSpace([[0.5]], [[1.0]], [[1.0]], [[0.0]], 2 * DT)])
    with pytest.raises(InputValueError):
        G.discretize(DT)


def test_simulate_is_the_recursion():
    G = DiscreteStateSpace([[0.5]], [[1.0]], [[2.0]], [[0.25]], DT)
    t = np.arange(5) * DT
    u = np.array([1.0, 0.0, 0.0, 2.0, 0.0])
    x, y = 0.0, []
    for uk in u:
        y.append(2.0 * x + 0.25 * uk)
        x = 0.5 * x + uk
    assert np.allclose(G.simulate(t, u)[:, 0], y, rtol=0, atol=1e-15)
    with pytest.raises(InputValueError):
        G.simulate(t * 2, u)


def test_discrete_plant_is_the_zoh_double_integrator_with_the_estimator():
    """(e, ė) evolve as the zero-order-hold image of the double integrator
    driven by v + ς (exact, a matrix exponential of a nilpotent matrix), r
    enters e with −1, the reading is e + n and ê is the base class's
    VelocityEstimator on the reading; n does not move (e, ė)."""
    from prr_dyn.control.base import VelocityEstimator
    n = 3
    est = VelocityEstimator(DT)
    P = sampled.discrete_plant(n, DT, est.alpha)
    Id, Z = np.eye(n), np.zeros((n, n))
    dbl = StateSpace(np.block([[Z, Id], [Z, Z]]), np.vstack([Z, Id]), np.eye(2 * n),
                     np.zeros((2 * n, n))).discretize(DT, "zoh")
    assert np.allclose(P.A[:2 * n, :2 * n], dbl.A, atol=1e-15)
    assert np.allclose(P.B[:2 * n, n:2 * n], dbl.B, atol=1e-18)      # ς
    assert np.allclose(P.B[:2 * n, 3 * n:], dbl.B, atol=1e-18)       # v
    assert np.allclose(P.B[:n, :n], -Id)                              # r
    assert np.all(P.B[:2 * n, 2 * n:3 * n] == 0)                      # n
    # the reading and its rate against the estimator on random error and
    # reading-error sequences
    rng = np.random.default_rng(0)
    e = rng.standard_normal((20, n)) * 1e-4
    nz = rng.standard_normal((20, n)) * 1e-6
    est.reset(e[0] * 0)
    x = np.zeros(4 * n)
    for k in range(20):
        x[:n] = e[k]                                  # impose e_k (the rest of the state is the filter)
        w = np.concatenate([np.zeros(2 * n), nz[k], np.zeros(n)])
        y = P.C[3 * n:] @ x + P.D[3 * n:] @ w
        v_ref = est.update(e[k] + nz[k])
        assert np.allclose(y[:n], e[k] + nz[k], rtol=1e-15, atol=0)
        assert np.allclose(y[n:], v_ref, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(v_ref).max()))
        xn = P.A @ x + P.B @ w
        x[2 * n:] = xn[2 * n:]
    with pytest.raises(InputValueError):
        sampled.discrete_plant(n, DT, 1.0)
