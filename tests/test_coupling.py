"""The coupling term of A-S (prr_dyn.thesis.coupling): its force from the
logged synchronization error, its share of the control force, and the lab
plant's effects switched off one at a time."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from prr_dyn import errors
from prr_dyn.simulation import plants
from prr_dyn.simulation.batch import simulate_batch
from prr_dyn.thesis import coupling, experiments


def _ctrl(gamma):
    kr, ke = np.diag([2.0, 3.0]), np.array([[10.0, 1.0], [1.0, 20.0]])
    return SimpleNamespace(lam=np.array([5.0, 5.0]), gamma=np.array(gamma), kr=kr, ke=ke)


def test_coupling_force_is_the_gamma_feedback():
    """f_c = −(K_r Λ + K_e) Γ ε: zero at Γ = 0, linear in ε, by hand for one sample."""
    eps = np.array([[1.0, -2.0], [0.5, 0.0]])
    np.testing.assert_array_equal(coupling.coupling_force(_ctrl([0.0, 0.0]), eps), 0.0)
    f = coupling.coupling_force(_ctrl([0.1, 0.2]), eps)
    K = np.array([[10.0 + 10.0, 1.0], [1.0, 15.0 + 20.0]])       # K_r Λ + K_e
    np.testing.assert_allclose(f[0], -K @ (np.array([0.1, 0.2]) * eps[0]), rtol=1e-14)
    np.testing.assert_allclose(coupling.coupling_force(_ctrl([0.1, 0.2]), 2 * eps), 2 * f, rtol=1e-14)
    with pytest.raises(errors.InputValueError, match="eps must be"):
        coupling.coupling_force(_ctrl([0.1, 0.2]), eps[:, :1])


def test_coupling_share_of_a_run():
    eps = np.array([[1.0, 0.0], [0.0, 0.0]])
    ctrl = _ctrl([0.1, 0.0])
    fc = np.linalg.norm(coupling.coupling_force(ctrl, eps), axis=1)
    tau = np.array([[10 * fc[0], 0.0], [0.0, 0.0]])
    s = coupling.coupling_share(ctrl, eps, tau)
    assert s["peak"] == pytest.approx(0.1) and s["rms"] == pytest.approx(0.1)   # the same sample
    with pytest.raises(errors.InputValueError, match="no force"):
        coupling.coupling_share(ctrl, eps, np.zeros((2, 2)))


def test_effects_switch_off_one_part_each(prr):
    st = experiments.setup("ch5-line", mech=prr)
    lab = plants.lab_plant(st, 2)
    off = {e: coupling.effect_off(st, lab, e) for e in coupling.EFFECTS}
    assert off["delay"].delay == 0 and off["delay"].drive_lag == lab.drive_lag
    assert off["drive_lag"].drive_lag == 0.0 and off["drive_lag"].delay == lab.delay
    assert off["geometry"].geometry is None and lab.geometry is not None
    np.testing.assert_array_equal(off["payload"].pi, st.plant.pi)
    np.testing.assert_array_equal(off["friction"].friction.coulomb, prr.drive_friction.coulomb)
    np.testing.assert_array_equal(off["friction"].friction.viscous, prr.drive_friction.viscous)
    with pytest.raises(errors.InputValueError, match="unknown effect"):
        coupling.effect_off(st, lab, "backlash")


def test_adaptive_has_no_coupling_force_and_as_has_some(prr):
    """On one short lab run (ch5-line, 0.2 s): adaptive's Γ = 0 gives no
    coupling force at all; A-S's is a nonzero share below the whole force."""
    st = experiments.setup("ch5-line", mech=prr)
    gains = experiments.LAB_TUNED["as"]
    for c in ("adaptive", "as"):
        r = simulate_batch(st, c, seeds=[0], plants=[plants.lab_plant(st, 0)], controller_options=gains,
                           threads=1, signals=True)
        s = coupling.coupling_share(r.controllers[0], r.logs[0]["eps"], r.results[0].tau_cmd)
        if c == "adaptive":
            assert s["rms"] == 0.0 and s["peak"] == 0.0
        else:
            assert 0.0 < s["rms"] < 1.0


def test_gamma0_claims_reuse_the_tuned_runs_when_the_gains_agree():
    """A-S and adaptive are tuned to the same bandwidth on both plants, so
    the thesis's Γ = 0 judgment pairs the tuned runs themselves (no run is
    added) and its difference is A-S's minus adaptive's, run by run."""
    from prr_dyn.thesis import repeated
    for tuned in (experiments.TUNED_BANDWIDTH, {c: g["bandwidth"] for c, g in experiments.LAB_TUNED.items()}):
        assert tuned["as"] == tuned["adaptive"]
    rows = [{"experiment": "ch5-line", "payload": False, "plant": p, "controller": c, "replicate": r,
             repeated.METRIC: (0.5 if c == "as" else 0.6) + 0.01 * r}
            for p in ("ideal", "lab") for c in ("as", "adaptive") for r in range(4)]
    stats = repeated.Repeated(rows, 4, ["ideal", "lab"])
    claims = repeated.gamma0_claims([("ch5-line", False, ("as", "adaptive", "pid"))], stats)
    assert [c.context for c in claims] == ["ch5-line, plant ideal", "ch5-line, plant lab"]
    for c in claims:
        assert c.verdict == "holds" and c.mean_difference == pytest.approx(-0.1) and "same gains" in c.claim
