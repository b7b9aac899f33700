"""Drive friction model (prr_dyn.model.friction): the linear form the
regressor uses equals the force the plant applies."""
import casadi as ca
import numpy as np
import pytest

from prr_dyn.errors import InputValueError
from prr_dyn.model.friction import DriveFriction


def test_basis_times_coefficients_is_the_force():
    fr = DriveFriction.make(3, viscous=[8.0, 9.0, 10.0], coulomb=[20.0, 25.0, 30.0],
                            static=[30.0, 35.0, 40.0], stribeck_velocity=0.01, smoothing=1e-3)
    v = np.array([-0.2, 3e-4, 0.015])
    f = fr.force(v)
    lin = np.einsum("ij,ij->i", fr.basis(v), fr.coefficients)
    # the two are the same expression rearranged: round-off of O(40 N) terms
    assert np.allclose(f, lin, rtol=0, atol=1e-12)
    # CasADi symbols give the same numbers
    x = ca.SX.sym("v", 3)
    g = ca.Function("g", [x], [fr.force(x)])
    assert np.allclose(np.asarray(g(v)).ravel(), f, rtol=0, atol=1e-12)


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
