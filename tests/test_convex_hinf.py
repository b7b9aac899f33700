"""H∞ norm by the Hamiltonian level-set algorithm against known norms."""
import numpy as np
import pytest

from prr_dyn.control.convex.hinf import hinf_norm
from prr_dyn.control.convex.statespace import StateSpace
from prr_dyn.errors import InputValueError

#: Requested relative accuracy, and the check: the true norm lies in
#: [value, value (1 + 2 tol)] (the algorithm's certificate).
TOL = 1e-10


def second_order(w0, z):
    return StateSpace([[0, 1], [-w0 ** 2, -2 * z * w0]], [[0], [w0 ** 2]], [[1, 0]], [[0]])


@pytest.mark.parametrize("z", [0.02, 0.1, 0.3, 0.5, 0.69])
def test_second_order_resonance_peak(z):
    """‖ω₀²/(s² + 2ζω₀s + ω₀²)‖∞ = 1/(2ζ√(1−ζ²)) at ω₀√(1−2ζ²) (ζ < 1/√2)."""
    w0 = 37.0
    h = hinf_norm(second_order(w0, z), tol=TOL)
    exact = 1 / (2 * z * np.sqrt(1 - z * z))
    assert h.value <= exact * (1 + 1e-12) and exact <= h.upper * (1 + 1e-12)
    assert h.value == pytest.approx(exact, rel=2 * TOL)
    assert h.frequency == pytest.approx(w0 * np.sqrt(1 - 2 * z * z), rel=1e-3)


def test_mimo_block_diagonal_and_feedthrough():
    """diag(G₁, G₂, (s + 5)/(s + 1)): the norm is the largest of the blocks'
    (G₁ with ζ = 0.2 peaks at 2.55; the lead is 5 at ω = 0)."""
    g1, g2 = second_order(10.0, 0.2), second_order(3.0, 0.3)
    A = np.zeros((5, 5))
    A[:2, :2], A[2:4, 2:4], A[4, 4] = g1.A, g2.A, -1.0
    B = np.zeros((5, 3))
    B[:2, 0], B[2:4, 1], B[4, 2] = g1.B[:, 0], g2.B[:, 0], 1.0
    C = np.zeros((3, 5))
    C[0, :2], C[1, 2:4], C[2, 4] = g1.C[0], g2.C[0], 4.0
    D = np.diag([0.0, 0.0, 1.0])
    h = hinf_norm(StateSpace(A, B, C, D), tol=TOL)
    assert h.value == pytest.approx(5.0, rel=2 * TOL)
    # and with the lead made small (0.6 at ω = 0), the ζ = 0.2 block wins
    C[2, 4] = 0.1
    h = hinf_norm(StateSpace(A, B, C, np.diag([0.0, 0.0, 0.5])), tol=TOL)
    assert h.value == pytest.approx(1 / (2 * 0.2 * np.sqrt(0.96)), rel=2 * TOL)


def test_random_system_upper_bounds_a_dense_grid():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(10, 10))
    A -= (np.linalg.eigvals(A).real.max() + 0.2) * np.eye(10)
    G = StateSpace(A, rng.normal(size=(10, 3)), rng.normal(size=(2, 10)), rng.normal(size=(2, 3)))
    h = hinf_norm(G, tol=TOL)
    w = np.logspace(-3, 3, 4000)
    grid = max(np.linalg.norm(M, 2) for M in G.freqresp(w))
    assert grid <= h.upper * (1 + 1e-12)
    # the grid comes close (it is only a lower bound: 4000 points)
    assert grid >= 0.99 * h.value
    assert np.linalg.norm(G(1j * h.frequency), 2) == pytest.approx(h.value, rel=1e-12)


def test_unstable_system_is_refused():
    with pytest.raises(InputValueError):
        hinf_norm(StateSpace([[1.0]], [[1.0]], [[1.0]], [[0.0]]))
