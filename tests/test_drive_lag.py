"""The drive's current-loop lag (prr_dyn.model.drive_lag): its exact
discretization, its checks, T_a = 0 as the drive without lag, and the A-S
prediction told of it pairing each hold interval with the force the plant
applied there. (The lag in the plant's loops, compiled and Python:
tests/test_plant_friction.py.)"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import integrate

from prr_dyn import errors
from prr_dyn.control import base, registry
from prr_dyn.model.drive_lag import checked_lag, lag_coefficients, lag_step
from prr_dyn.simulation import plants
from prr_dyn.simulation.simulator import Simulator
from prr_dyn.thesis import experiments


def test_lag_discretization_is_exact_for_a_held_command():
    """For a command c held over Δt from the output ℓ_0, lag_step gives the
    continuous lag's output at Δt and its mean over the interval, u(t) =
    c + (ℓ_0 − c) exp(−t/T_a). Tolerances: the closed forms agree to
    round-off (1e-14 relative); quad integrates the smooth exponential to
    its default 1.5e-8 relative request, measured ~1e-16, so 1e-12."""
    T, dt = 6.8e-4, 1e-3
    a, b = lag_coefficients(T, dt)
    ell0, c = np.array([120.0, -3.0]), np.array([-40.0, 7.5])
    mean, ell1 = lag_step(c, ell0, a, b)
    np.testing.assert_allclose(ell1, c + (ell0 - c) * np.exp(-dt / T), rtol=1e-14)
    quad = [integrate.quad(lambda t, ci=ci, li=li: ci + (li - ci) * np.exp(-t / T), 0, dt)[0] / dt
            for ci, li in zip(c, ell0, strict=True)]
    np.testing.assert_allclose(mean, quad, rtol=1e-12)
    # a constant command is reached: unit gain at rest
    ell = ell0
    for _ in range(200):                      # 200 Δt ≈ 294 T_a: e^-294 below round-off
        u, ell = lag_step(c, ell, a, b)
    np.testing.assert_allclose(u, c, rtol=1e-14)


def test_no_lag_passes_the_force_unchanged():
    """T_a = 0: the coefficients are 0 and the applied force is the
    received one to the last bit, whatever the lag's state."""
    assert lag_coefficients(0.0, 1e-3) == (0.0, 0.0)
    rng = np.random.default_rng(7)
    c, ell = 1e3 * rng.normal(size=5), rng.normal(size=5)
    u, ell1 = lag_step(c, ell, 0.0, 0.0)
    np.testing.assert_array_equal(u, c)
    np.testing.assert_array_equal(ell1, c)


@pytest.mark.parametrize("bad", [-1e-4, float("nan"), float("inf"), True, "1ms", None])
def test_a_bad_lag_is_refused(prr, bad):
    """A drive lag must be a finite number of seconds >= 0: the plant and
    the A-S prediction refuse anything else, naming the field."""
    with pytest.raises(errors.InputValueError, match="plant drive_lag must be a finite"):
        dataclasses.replace(experiments.setup("ch4-line", mech=prr).plant, drive_lag=bad)
    with pytest.raises(errors.InputValueError, match="^drive_lag must be a finite"):
        checked_lag(bad, "drive_lag")


def test_ideal_plant_has_no_lag_and_applies_the_clipped_command(prr):
    """The ideal plant (T_a = 0, no delay), compiled PID: the applied force
    is the clipped command to the last bit, as before the lag existed."""
    st = experiments.setup("ch4-line", mech=prr)
    assert st.plant.drive_lag == 0.0
    sim = Simulator(prr, st.plant, dt=st.dt)
    ctx = base.ControllerContext(prr, base.ControllerModel(prr, st.plant.armature, resources=sim.res),
                                 st.dt, st.plant.force_limit, st.experiment, st.reference)
    res = sim.run(registry.make("pid", ctx), st.reference, compiled=True, progress=False)
    lim = st.plant.force_limit
    np.testing.assert_array_equal(res.tau, np.minimum(np.maximum(res.tau_cmd, -lim), lim))


def test_as_prediction_told_the_drive_pairs_the_applied_force(prr):
    """ch4-line on the lab plant (delay 1, drive lag), A-S in the Python
    loop: told the delay and the lag, the prediction filters, for the hold
    interval [t_{k−1}, t_k), exactly the force the plant applied there
    (the same clip and lag_step on the same numbers); not told, it filters
    the command of sample k−1, which differs from it by the delay and the lag."""
    st = experiments.setup("ch4-line", mech=prr)
    st.plant = plants.plant_profile(st, "lab", 0)
    assert st.plant.delay == 1 and st.plant.drive_lag > 0
    sim = Simulator(prr, st.plant, dt=st.dt)
    seen = {}
    for told in (True, False):
        ctx = base.ControllerContext(prr, base.ControllerModel(prr, st.plant.armature, resources=sim.res),
                                     st.dt, st.plant.force_limit, st.experiment, st.reference)
        opts = {"delay": 1, "drive_lag": st.plant.drive_lag} if told else {}
        ctrl = registry.make("as", ctx, **st.experiment.controller_options("as"), **opts)
        res = sim.run(ctrl, st.reference, compiled=False, progress=False)
        seen[told] = (ctrl.run_logs["tau_in"][1:], res.tau)       # the filter's force input, k >= 1
    forces, applied = seen[True]
    assert forces.shape == (len(applied) - 1, 3)        # one interval per sample from k = 1
    np.testing.assert_array_equal(forces, applied[:-1])
    forces, applied = seen[False]
    assert np.abs(forces - applied[:-1]).max() > 10.0   # N: a sample late and lagged
