"""Drive friction model (prr_dyn.model.friction): the linear form the
regressor uses equals the force the plant applies."""
import numpy as np
import pytest

from prr_dyn.errors import InputValueError
from prr_dyn.model.friction import DriveFriction


def test_basis_times_coefficients_is_the_force():
    """The linear form the regressor uses (basis · coefficients) is the force
    the plant applies: the identification's columns and the plant's
    friction are two codes of docs/plant.md's f(v)."""
    fr = DriveFriction.make(3, viscous=[8.0, 9.0, 10.0], coulomb=[20.0, 25.0, 30.0],
                            static=[30.0, 35.0, 40.0], stribeck_velocity=0.01, smoothing=1e-3)
    v = np.array([-0.2, 3e-4, 0.015])
    lin = np.einsum("ij,ij->i", fr.basis(v), fr.coefficients)
    # the same terms summed in another order: round-off of O(40 N) terms
    np.testing.assert_allclose(fr.force(v), lin, rtol=0, atol=1e-12)


def test_force_in_its_limiting_regimes():
    """f(v) = b v + tanh(v/ε)[F_c + (F_s − F_c) e^{−(v/v_s)²}] (docs/plant.md)
    in the regimes where it is known without the formula: far above v_s only
    b v + F_c is left (v = 10 v_s: e^{−100} < 1e-43, tanh(v/ε) = 1 in double
    precision); between ε and v_s the break-away force F_s (v = v_s/100 =
    100 ε: e^{−(v/v_s)²} = 1 − 1e-4, tanh = 1: within 1.1e-4 of F_s − F_c); below ε
    the linear stick b v + (F_s/ε) v (tanh x = x − x³/3: 1e-4 relative at
    x = 1/60); f(0) = 0; odd."""
    b, Fc, Fs, vs, eps = 8.0, 20.0, 30.0, 0.01, 1e-6
    fr = DriveFriction.make(1, viscous=b, coulomb=Fc, static=Fs, stribeck_velocity=vs, smoothing=eps)
    def f(v):
        return float(fr.force(np.array([v]))[0])
    assert f(0.1) == pytest.approx(b * 0.1 + Fc, rel=1e-14, abs=0)
    assert f(vs / 100) == pytest.approx(b * vs / 100 + Fs, rel=0, abs=1.1e-4 * (Fs - Fc))
    v = eps / 60
    assert f(v) == pytest.approx(b * v + Fs * v / eps, rel=1e-4)
    assert f(0.0) == 0.0
    for v in (3e-7, 2e-3, 0.5):
        assert f(-v) == -f(v)


def test_friction_opposes_motion_and_dips_past_break_away():
    fr = DriveFriction.make(1, viscous=0.0, coulomb=20.0, static=30.0, stribeck_velocity=0.01)
    f = fr.force(np.array([0.005, 0.05, 1.0]))
    assert f[0] > f[1] > 0           # Stribeck dip: static above Coulomb at low speed
    assert abs(f[2] - 20.0) < 1e-9   # far above v_s only Coulomb is left (e^-1e4 = 0)
    assert np.allclose(fr.force(-np.array([0.005])), -f[:1])


@pytest.mark.parametrize("kw", [dict(viscous=-1.0), dict(coulomb=-0.1), dict(static=-2.0),
                                dict(stribeck_velocity=0.0), dict(smoothing=-1e-3),
                                dict(coulomb=float("nan"))])
def test_bad_friction_is_refused(kw):
    with pytest.raises(InputValueError, match="friction"):
        DriveFriction.make(2, joints=["slider_1", "slider_2"], **kw)


def test_plant_profiles_by_name():
    from prr_dyn.simulation.plants import plant_profile, profile_names

    class _Setup:
        plant = object()
    assert "ideal" in profile_names()
    assert plant_profile(_Setup(), "ideal", 3) is _Setup.plant
    with pytest.raises(InputValueError, match="unknown plant profile 'nope'"):
        plant_profile(_Setup(), "nope")
    with pytest.raises(InputValueError, match="variation"):
        plant_profile(_Setup(), "ideal", -1)
