"""The loop-decoupling split and the plant step's structured kernels.

The structured kernels (:func:`prr_dyn.symbolic.step._structured_kernels`)
compute the actuated step's ODE through per-leg solves; they must give what
the actuated kernels give, to round-off, on the plant with and without
calibration errors. Tolerances: both sides are the same mathematics through
different factorizations of matrices conditioned ≤ 1e2 (the split's
measured cond(K_d), cond(T_a) at the reference), so they agree to ~1e2 ulps
of the largest entry; 1e-12 relative leaves a factor ~40 above that and is
far below any wrong term (a missing bias or a wrong sign moves them by O(1)).
"""
from __future__ import annotations

import numpy as np
import pytest

from prr_dyn.model.coordinates import independent_coordinates
from prr_dyn.model.geometry import layout as geometry_layout
from prr_dyn.model.mechanism import load
from prr_dyn.simulation.simulator import PlantConfig
from prr_dyn.symbolic import reduced, step

REL = 1e-12


def test_split_found_on_platforms_and_refused_elsewhere(prr, five_bar):
    split, why = independent_coordinates(prr)
    assert why == "" and split.body == "wrist_1"
    assert sorted(split.independent) == [0, 1, 2]        # slider_1, elbow_1, wrist_1
    assert [len(b) for b in split.blocks] == [2, 2]       # one block per leg
    assert max(split.condition) < 1e3     # measured 1.4 and 50: far from the 1e6 refusal, far from 1
    none, why = independent_coordinates(five_bar)
    assert none is None and "two loops" in why
    none, why = independent_coordinates(load("delta"))
    assert none is None and "6 coordinates for 3 degrees of freedom" in why


def _random_state(mech, rng, plant_rf, gamma):
    """A closed configuration of the plant near the reference, and velocities."""
    qa = mech.neutral[mech.idx_qa] + rng.uniform(-0.01, 0.01, mech.n) * mech.characteristic_length
    q, _, ok = plant_rf.closure(qa, mech.neutral, gamma)
    assert float(ok) == 1.0
    return np.array(q).ravel(), rng.uniform(-0.3, 0.3, mech.n)


@pytest.mark.parametrize("with_errors", [False, True])
def test_structured_kernels_equal_the_actuated_ones(prr, with_errors):
    mech = prr
    rng = np.random.default_rng(3)
    plant_rf = reduced.reduced_functions(mech, geometry=True)
    lay = geometry_layout(mech)
    n_g = plant_rf.phi.size1_in(1)
    gamma = np.where(lay.active, rng.uniform(-1e-3, 1e-3, n_g), 0.0) if with_errors else np.zeros(n_g)
    split, _ = independent_coordinates(mech)
    fd, stage, vres = step._structured_kernels(mech, plant_rf, split, n_g, nominal=not with_errors)
    sf = step.step_functions(mech)                         # plant_fd: the actuated forward dynamics
    plant = PlantConfig.default(mech)
    fric = step.friction_vector(plant.friction)
    for _ in range(3):
        q, dq = _random_state(mech, rng, plant_rf, gamma)
        tau = rng.uniform(-20, 20, mech.n)
        ddq, P, b, res = (np.array(x) for x in fd(q, dq, tau, plant.pi, plant.armature, fric, gamma))
        ref = np.array(sf.plant_fd(q, dq, tau, plant.pi, plant.armature, fric, gamma)).ravel()
        assert np.allclose(ddq.ravel(), ref, rtol=0, atol=REL * np.abs(ref).max())
        T, Tdot = (np.array(x) for x in plant_rf.T(q, dq, gamma))
        nv = mech.model.nv
        Ti, Ta = P[:nv], P[nv:]
        assert np.allclose(Ti @ np.linalg.solve(Ta, np.eye(mech.n)), T, rtol=0, atol=REL)
        # b − T b_a is Ṫ q̇_a of the actuated split
        Tdq = (Tdot @ dq).ravel()
        bb = b.ravel()
        assert np.allclose(bb - T @ bb[mech.idx_a], Tdq, rtol=0, atol=REL * max(1, np.abs(Tdq).max()))
        # q is closed to the closure tolerance (1e-14 m per metre) and K T = 0 holds to round-off of
        # velocities ~0.3 m/s: both far below 1e-13, while a wrong T would leave O(|dq|)
        assert res.item() < 1e-13 and float(vres(q, dq, gamma)) < 1e-13
        # the inner stage: prediction + Newton step, against the actuated stage closure
        d = rng.uniform(-1e-4, 1e-4, mech.n)
        bias = 1e-6 * bb
        q_s = np.array(stage(q, P, bias, d, gamma)).ravel()
        q_ref = np.array(step._stage_closure(mech, plant_rf, n_g)(q, T, 1e-6 * Tdq, d, gamma)).ravel()
        # same prediction and Newton step through two factorizations: round-off of entries ~1 (~1e-15);
        # a wrong step differs by the prediction's O(|d|²) ≈ 1e-8
        assert np.abs(q_s - q_ref).max() < 1e-13


def test_nominal_step_refuses_calibration_errors(prr):
    """The nominal-geometry step reports not converged for a γ it does not model."""
    sf = step.step_functions(prr, geometry=False)
    plant = PlantConfig.default(prr)
    n_g = sf.step.size1_in(10)
    args = [prr.neutral[prr.idx_qa], np.zeros(prr.n), prr.neutral, np.zeros(prr.n), plant.pi, plant.armature,
            step.friction_vector(plant.friction), 1e-3, np.zeros(prr.n), 0.0]
    ok = float(sf.step(*args, np.zeros(n_g))[5])
    gamma = np.zeros(n_g)
    gamma[np.flatnonzero(geometry_layout(prr).active)[0]] = 1e-4
    bad = float(sf.step(*args, gamma)[5])
    assert (ok, bad) == (1.0, 0.0)


def test_variants_agree_at_nominal_geometry(prr):
    """With γ = 0 both variants of the step compute the same step (round-off)."""
    plant = PlantConfig.default(prr)
    fns = [step.step_functions(prr, geometry=g).step for g in (False, True)]
    n_g = fns[0].size1_in(10)
    args = [prr.neutral[prr.idx_qa], np.full(prr.n, 0.2), prr.neutral, np.full(prr.n, 5.0), plant.pi,
            plant.armature, step.friction_vector(plant.friction), 1e-3, np.zeros(prr.n), 0.0, np.zeros(n_g)]
    a, b = ([np.array(x).ravel() for x in f(*args)] for f in fns)
    for x, y in zip(a[:3], b[:3], strict=True):
        # the variants differ only by folded zeros (x + 0·y): a few ulps of entries ≤ 1e-1 after one
        # 1 ms step; a different ODE in one variant would differ at the step's own scale (~1e-4)
        assert np.abs(x - y).max() < 1e-15
