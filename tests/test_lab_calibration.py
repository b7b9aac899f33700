"""The identified ``lab`` profile (docs/plant.md, "Identification"): its
constants (friction, drive lag) within their stated physical bounds, its
geometric draw, the gains tuned on it, and the mechanism by which it
raises PID's error (the delay and the drive lag limit its bandwidth).

The identification itself (least squares on the thesis's ch. 4 tables) is
``scripts/identify_lab.py``; its rows and targets: tests/test_lab_identification.py."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from prr_dyn import errors
from prr_dyn.cli import main as cli_main
from prr_dyn.simulation import plants, tuning
from prr_dyn.simulation.batch import simulate_batch
from prr_dyn.simulation.experiment import resolve
from prr_dyn.thesis import experiments
from prr_dyn.thesis import prr as prr_thesis
from prr_dyn.thesis.experiments import LAB_TUNED, TUNED_BANDWIDTH

#: Lead of the P-R-R's ball screw (m per revolution, thesis §4.2): the
#: Coulomb force F at the slider is 2π T / lead for a torque T at the motor.
LEAD = 0.006


def test_lab_friction_within_its_physical_bounds(prr):
    """The identified scale sits in its bounds; at both bounds the Coulomb force is
    the stated 0.02-0.1 N m at the motor, the break-away above it, and the
    smoothed stick keeps one RK4 substep accurate (ε scales with the forces)."""
    lo, hi = plants.LAB_FRICTION_SCALE_BOUNDS
    assert 0 < lo <= plants.LAB_FRICTION_SCALE <= hi
    for s, torque in ((lo, 0.02), (hi, 0.1)):
        fr = plants.lab_friction(prr, s)
        # 2π T / lead of the stated torque, to the round-off of the 40 N × s product
        np.testing.assert_allclose(fr.coulomb * LEAD / (2 * np.pi), torque, rtol=0.05)
        assert np.all(fr.static > fr.coulomb)
        assert plants.stick_rate(prr, fr, 1e-3).max() < 1.0
    with pytest.raises(errors.InputValueError, match="scale must be >= 0"):
        plants.lab_friction(prr, -0.5)


def test_lab_geometry_is_a_draw_within_the_tolerances(prr, five_bar):
    """The lab plant's γ: the P-R-R's draw within CALIBRATION_TOLERANCES
    from the variation's generator after the payload's draw, the same for
    the same variation, another for another; nominal (None) on the ideal
    plant and for a mechanism without tolerances."""
    st = experiments.setup("ch4-line", mech=prr)
    a, a2, b = (plants.plant_profile(st, "lab", k) for k in (2, 2, 5))
    assert st.plant.geometry is None
    np.testing.assert_array_equal(a.geometry, a2.geometry)
    assert np.abs(a.geometry - b.geometry).max() > 0
    rng = plants.variation_rng("lab", 2)
    rng.uniform(-1.0, 1.0)                      # the payload's draw comes first
    np.testing.assert_array_equal(a.geometry,
                                  plants.LAB_GEOMETRY_SCALE * prr_thesis.calibration_errors(prr, rng))
    tol = max(t for pair in prr_thesis.CALIBRATION_TOLERANCES.values() for t in pair)
    assert np.abs(a.geometry).max() <= plants.LAB_GEOMETRY_SCALE * tol
    assert plants.geometry_draw(five_bar, plants.variation_rng("lab", 0)) is None


def test_tuned_options_are_the_callers_unless_gains_are_given():
    exp = experiments.get("ch4-line")
    assert plants.tuned_options("lab", "pid", experiment=exp) == LAB_TUNED["pid"]
    assert plants.tuned_options("ideal", "pid", experiment=exp) == {}
    # options that set no gain are kept beside the tuned gains
    assert plants.tuned_options("lab", "as", {"k0": 2.0}, exp) == {**LAB_TUNED["as"], "k0": 2.0}
    # any gain of the caller's: the profile's gains are not mixed in
    assert plants.tuned_options("lab", "pid", {"kp": 1e5}, exp) == {"kp": 1e5}
    # the lab tuning is the P-R-R presets': an experiment without it has none
    assert plants.tuned_options("lab", "pid", experiment=resolve("stewart-6dof")) == {}
    assert plants.tuned_options("lab", "pid") == {}
    with pytest.raises(errors.InputValueError, match="unknown plant profile 'bench'"):
        plants.tuned_options("bench", "pid")


def test_tune_cli_refuses_an_unknown_plant(capsys):
    assert cli_main(["tune", "prr-tuning", "--plant", "bench", "--quick"]) == 2
    assert "unknown plant profile 'bench'" in capsys.readouterr().err


def test_lab_drive_lag_within_its_physical_bounds():
    """The calibrated current-loop lag lies within its stated bounds, and
    they are the stated current-loop bandwidths 1/(2π T_a): 106 Hz-1.6 kHz."""
    lo, hi = plants.LAB_DRIVE_LAG_BOUNDS
    assert 0 < lo <= plants.LAB_DRIVE_LAG <= hi
    bandwidth_hz = 1 / (2 * np.pi * np.array([hi, lo]))
    # the stated bandwidths, to their rounding to 3 significant figures
    np.testing.assert_allclose(bandwidth_hz, [106.0, 1592.0], rtol=5e-3)


def test_delay_and_lag_limit_pid_and_the_lab_gains_keep_it_stable(prr):
    """ch4-line, one batch: PID at the ideal plant's tuned ω on the ideal
    plant and on the lab plant; at the lab's tuned ω on the lab plant; two
    grid points above it (136.7 rad/s; the point between, 118.0 rad/s, the
    protocol rejects for its force ripple at rest on the tuning path) on
    the lab plant without its drive lag and with it. The sample of delay
    at the ideal's ω makes the loop oscillate against the force limits
    (most samples saturated, the ideal run none); the drive lag does the
    same at 136.7 rad/s, where the plant without it is stable. So the lag
    is what lowers PID's bandwidth, and with it raises its error above the
    lag-free plant's (what the identification rests on)."""
    st = experiments.setup("ch4-line", mech=prr)
    lab = plants.plant_profile(st, "lab", 0)
    no_lag = dataclasses.replace(lab, drive_lag=0.0)
    w_lab = LAB_TUNED["pid"]["bandwidth"]
    w_next = tuning.GRID[np.argmin(np.abs(tuning.GRID - w_lab)) + 2]   # 136.7 rad/s
    res = simulate_batch(st, "pid", plants=[st.plant, lab, lab, no_lag, lab], seeds=0, threads=1,
                         controller_options=[{"bandwidth": TUNED_BANDWIDTH["pid"]}] * 2
                         + [{"bandwidth": w_lab}] + [{"bandwidth": w_next}] * 2)
    sat = res.metrics["saturated_fraction"]
    err = res.metrics["max_abs_error_q_mm"].max(axis=1)
    assert sat[0] == 0 and sat[2] == 0 and sat[3] == 0
    # a limit cycle, not a transient clip (measured 99 % and 65 % of the samples)
    assert sat[1] > 0.5 and sat[4] > 0.2
    # measured 0.68 against 0.23 mm (ideal) and 0.51 mm (no lag, 136.7 rad/s);
    # run to run (seeds, variations) they vary by ~0.002 mm, so these
    # factors fail only if the mechanism is gone
    assert err[2] > 1.5 * err[0]
    assert err[2] > 1.15 * err[3]
