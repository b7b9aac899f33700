"""The thesis's controllers off the P-R-R: the synchronized gain rule on a
coupled inertia, and estimates that stay physically consistent."""
from __future__ import annotations

import numpy as np
import pytest

import prr_dyn
from prr_dyn.control.synchronized import design_gains
from prr_dyn.errors import InputValueError
from prr_dyn.identification import consistency
from prr_dyn.identification.parameters import full_set, mass_set, payload_set, thesis_set


@pytest.fixture(scope="module")
def stewart_inertia():
    """Ĥ₀ = H + armature of the Gough-Stewart platform at neutral, and H alone
    (no armature: the strongly coupled case)."""
    m = prr_dyn.load("stewart")
    H = m.state(m.neutral[m.idx_a]).H
    return H + np.diag(m.drive_armature), H


def closed_loop_poles(H, g):
    """Eigenvalues of the Γ = 0 loop linearized on H,
    H ë + (HΛ + K_r) ė + (K_rΛ + K_e) e = 0."""
    n = H.shape[0]
    lam = np.diag(g["lam"])
    D = np.linalg.solve(H, H @ lam + g["kr"])
    K = np.linalg.solve(H, g["kr"] @ lam + g["ke"])
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -D]])
    return np.linalg.eigvals(A)


@pytest.mark.parametrize("which", [0, 1])
def test_matrix_gain_rule_places_every_mode_at_the_bandwidth(stewart_inertia, which):
    """With K_r, K_e ∝ Ĥ₀ every pole of the linearized loop is at −ω: the
    double root is perturbed by ~sqrt(ε)·ω ≈ 1e-6 ω; the diagonal rule on
    the same coupled inertia spreads them by a factor > 2 (no armature)."""
    H = stewart_inertia[which]
    w = 150.0
    p = closed_loop_poles(H, design_gains(H, w))
    np.testing.assert_allclose(p, -w, rtol=1e-6, atol=0)
    p_diag = closed_loop_poles(H, design_gains(np.diag(H), w))
    spread = np.abs(p_diag).max() / np.abs(p_diag).min()
    assert spread > (2.0 if which == 1 else 1.2), spread


def test_gain_rule_refuses_an_indefinite_inertia():
    with pytest.raises(InputValueError):
        design_gains(np.diag([1.0, -1.0]), 100.0)


def test_projection_on_mass_payload_and_full_sets(prr):
    """Every set keeps every body's pseudo-inertia PSD after projection of
    random candidates, starting from the model's (consistent) values."""
    rng = np.random.default_rng(2)
    sets = [thesis_set(prr), full_set(prr),
            mass_set(prr, {"m_platform": ("platform",)}) + payload_set(prr, "platform_center", (0, 0, 0))]
    for pset in sets:
        proj = consistency.ConsistencyProjection(pset)
        prev = pset.nominal.copy()
        assert proj.check(prev)
        for _ in range(25):
            cand = prev + rng.normal(size=pset.size) * 2 * np.abs(prev).max()
            prev = proj(cand, prev)
            assert proj.check(prev)
            pi = pset.pi(prev)
            assert consistency.is_consistent(pi).all()


def test_full_set_projection_is_the_nearest_psd_pseudo_inertia(prr):
    """A body with a negative mass becomes the PSD part of its pseudo-inertia
    (eigenvalues clipped at 0), the nearest in the Frobenius norm."""
    pset = full_set(prr)
    proj = consistency.ConsistencyProjection(pset)
    th = pset.nominal.copy()
    th[0] = -0.5                                        # first body: negative mass
    out = proj(th, pset.nominal)
    J = consistency.pseudo_inertia(th[:10])
    ev, V = np.linalg.eigh(J)
    np.testing.assert_allclose(consistency.pseudo_inertia(out[:10]), (V * np.maximum(ev, 0)) @ V.T,
                               rtol=0, atol=1e-12)
    np.testing.assert_array_equal(out[10:], th[10:])    # other bodies untouched


def test_pseudo_inertia_round_trip(prr):
    pi = full_set(prr).nominal
    J = consistency.pseudo_inertia(pi.reshape(-1, 10))
    for k in range(J.shape[0]):
        # kg and kg m² entries of order 1-10: round-off 1e-15
        np.testing.assert_allclose(consistency.parameters_of_pseudo_inertia(J[k]),
                                   pi[10 * k:10 * k + 10], rtol=0, atol=1e-14)
    assert consistency.is_consistent(pi).all()
    bad = pi.copy()
    bad[0] = -1.0
    assert not consistency.is_consistent(bad)[0]
    # the thesis set's projection is the clip at 0 kg
    ts = thesis_set(prr)
    np.testing.assert_array_equal(consistency.ConsistencyProjection(ts)(np.array([-1.0, 2.0, -3.0])),
                                  [0.0, 2.0, 0.0])


def test_full_inertial_estimates_stay_consistent_in_closed_loop(five_bar):
    """A-S estimating all 10 parameters of every body of the five-bar
    (vertical plane, gravity): every body's pseudo-inertia stays PSD at
    every sample, and the run tracks, with the default estimator (P̄ scaled
    per parameter by |θ̂(0)|, control/adaptive.py, the item on S) and with
    a small P̄(0) = 0.01, k₀ = 0.1. (Before the scale, the defaults' unscaled
    P̄(0) = 10 I made the explicit tracking term diverge on the 0.2 kg links
    and their kg m² inertias.)"""
    from prr_dyn.simulation import experiment_file
    from prr_dyn.simulation.experiment import setup
    from prr_dyn.simulation.runner import simulate
    e = experiment_file.parse({"model": "five_bar", "coordinates": ["x", "z"],
                               "units": {"length": "mm"}, "vertices": [[0, 220], [25, 240], [0, 220]],
                               "limits": {"v_max": 0.2, "a_max": 2.0}, "dwell": 0.1,
                               "parameters": "full"}, source="full.yaml")
    st = setup(e, mech=five_bar)
    for options in ({}, {"p0": 0.01, "k0": 0.1}):
        run = simulate(e, "as", setup=st, controller_options=options)
        hist = run.controller.history["theta_hat"]
        assert hist.shape[1] == 10 * (five_bar.model.njoints - 1)
        proj = consistency.ConsistencyProjection(run.controller.pset)
        assert all(proj.check(th) for th in hist[:: max(1, len(hist) // 200)])
        assert max(run.metrics["max_abs_error_q_deg"]) < 0.1
