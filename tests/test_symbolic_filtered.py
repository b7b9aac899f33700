"""The filtered regressor of the composite law (prr_dyn.identification.regressor) along a
smooth closed-chain motion of the five-bar (vertical plane: gravity acts)."""
import numpy as np
import pytest

import prr_dyn
from prr_dyn.errors import InputValueError
from prr_dyn.identification.regressor import FilteredRegressor
from prr_dyn.symbolic import reduced

LAM = 20.0          # 1/s: a 3 Hz prediction filter
DURATION = 0.4      # s


@pytest.fixture(scope="module")
def five_bar_functions():
    mech = prr_dyn.load("five_bar")
    mech.backend = "pinocchio"          # τ from the reference, independent of CasADi
    return mech, reduced.reduced_functions(mech)


def _run(mech, F, dt):
    """max |W π − τ_f| / max |τ_f| along q_a(t) = q0 + A sin(ω t + φ)."""
    q0 = mech.neutral[mech.idx_a]
    A, w, ph = np.array([0.15, 0.1]), np.array([2 * np.pi * 1.5, 2 * np.pi * 2.0]), np.array([0.3, 1.1])
    filt = FilteredRegressor(LAM, dt)
    err = scale = 0.0
    q_prev = None
    for t in np.arange(0.0, DURATION + dt / 2, dt):
        q_a, v_a, a_a = q0 + A * np.sin(w * t + ph), A * w * np.cos(w * t + ph), -A * w ** 2 * np.sin(w * t + ph)
        s = mech.state(q_a, v_a, q_guess=q_prev)
        q_prev = s.q
        tau = prr_dyn.inverse_dynamics(s, a_a)
        W, tau_f = filt.update(np.array(F.Y_momentum(s.q, v_a)), np.array(F.Y_momentum_bias(s.q, v_a)), tau)
        err, scale = max(err, np.abs(W @ F.pi - tau_f).max()), max(scale, np.abs(tau_f).max())
    return err / scale


def test_filtered_prediction_error_vanishes_to_second_order(five_bar_functions):
    """Wπ = τ_f holds exactly in continuous time; Tustin leaves O(Δt²):
    the observed order between Δt = 2 ms and 1 ms is 2 ± 0.3, and at 1 kHz
    the error is below 1e-5 of the filtered torque."""
    mech, F = five_bar_functions
    e2, e1 = _run(mech, F, 2e-3), _run(mech, F, 1e-3)
    order = np.log2(e2 / e1)
    assert 1.7 <= order <= 2.3, (e2, e1, order)
    assert e1 <= 1e-5      # measured 2.7e-6 (and 1.1e-5 at 2 ms, 4.3e-5 at 4 ms)


def test_filtered_regressor_bad_input():
    with pytest.raises(InputValueError):
        FilteredRegressor(0.0, 1e-3)
    with pytest.raises(InputValueError):
        FilteredRegressor(10.0, -1.0)
    f = FilteredRegressor(10.0, 1e-3)
    with pytest.raises(InputValueError):
        f.update(np.zeros((2, 3)), np.zeros((2, 4)), np.zeros(2))
    with pytest.raises(InputValueError):
        f.update(np.zeros((2, 3)), np.zeros((2, 3)), [np.nan, 0.0])
