"""Dynamics in actuated coordinates: T against finite differences of the
closure, inverse/forward dynamics consistency, power balance, and the YAML
description of the five-bar against its URDF+ description."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import prr_dyn
from prr_dyn.model import kinematics, properties


def states(mech, n=30, seed=5):
    return properties.sample_states(mech, n, seed)[0]


def test_T_is_derivative_of_closure(closed_chain):
    """T = ∂q/∂q_a: central differences of the solved closure, h = 1e-6
    (m or rad): truncation ~h²·‖q'''‖ ≈ 1e-12, round-off ≈ 1e-14/h = 1e-8
    relative to ‖T‖ ≈ 1, so 1e-7."""
    h = 1e-6
    for s in states(closed_chain):
        cols = []
        for j in range(closed_chain.n):
            e = np.zeros(closed_chain.n)
            e[j] = h
            qp = closed_chain.state(s.q_a + e, q_guess=s.q).q
            qm = closed_chain.state(s.q_a - e, q_guess=s.q).q
            cols.append((qp - qm) / (2 * h))
        T_fd = np.column_stack(cols)
        assert np.linalg.norm(T_fd - s.T) / np.linalg.norm(s.T) < 1e-7


def test_inverse_dynamics_matches_H_C_G(closed_chain):
    """τ = Tᵀ rnea(q, v, Tq̈ + Ṫq̇) equals Hq̈ + Cq̇ + G (two evaluation
    orders of the same float64 sums: 1e-12 relative)."""
    rng = np.random.default_rng(0)
    for s in states(closed_chain):
        qdd = rng.normal(size=closed_chain.n)
        tau = prr_dyn.inverse_dynamics(s, qdd)
        ref = s.H @ qdd + s.C @ s.v_a + s.G
        assert np.linalg.norm(tau - ref) <= 1e-12 * np.linalg.norm(ref)
        back = prr_dyn.forward_dynamics(s, tau)
        assert np.linalg.norm(back - qdd) <= 1e-10 * np.linalg.norm(qdd)


def test_gravity_acts_only_on_vertical_five_bar(prr, five_bar):
    s_prr, s_fb = states(prr, 1)[0], states(five_bar, 1)[0]
    assert np.abs(s_prr.G).max() < 1e-14          # horizontal plane: G = 0 (2.10)
    assert np.abs(s_fb.G).max() > 0.05            # N·m: links of 0.2/0.15 kg, ~0.1 m arms


def energy(state):
    """½ q̇ᵀHq̇ + V (J); V from pin.computePotentialEnergy on the tree."""
    mech = state.mechanism
    V = pin.computePotentialEnergy(mech.model, mech.model.createData(), state.q)
    return 0.5 * state.v_a @ state.H @ state.v_a + V


def test_power_balance(closed_chain):
    """d/dt(½q̇ᵀHq̇ + V) = q̇ᵀτ along q_a(t) = q_a + q̇t + ½q̈t², τ from the
    inverse dynamics; Richardson difference with the step of the property
    suite (fastest joint moves 1 mrad): error ~(1e-3)⁴ ≈ 1e-12 relative to
    |q̇ᵀτ| + |d/dt ½q̇ᵀHq̇|, bound 1e-8."""
    rng = np.random.default_rng(1)
    for s in states(closed_chain, 20):
        qdd = rng.normal(size=closed_chain.n) * np.abs(s.v_a).max()
        tau = prr_dyn.inverse_dynamics(s, qdd)

        def E(t, s=s, qdd=qdd):
            st = closed_chain.state(s.q_a + s.v_a * t + 0.5 * qdd * t * t, s.v_a + qdd * t, q_guess=s.q)
            return np.array([energy(st)])
        dE = properties.richardson(E, properties.richardson_step(s))[0]
        power = s.v_a @ tau
        scale = abs(power) + abs(s.v_a @ s.H @ qdd)
        assert abs(dE - power) <= 1e-8 * scale


def test_potential_energy_nonzero_on_five_bar(five_bar):
    s = states(five_bar, 1)[0]
    h = 1e-6
    dV = [(pin.computePotentialEnergy(five_bar.model, five_bar.model.createData(),
                                      five_bar.state(s.q_a + h * e, q_guess=s.q).q)
           - pin.computePotentialEnergy(five_bar.model, five_bar.model.createData(),
                                        five_bar.state(s.q_a - h * e, q_guess=s.q).q)) / (2 * h)
          for e in np.eye(2)]
    # G = ∂V/∂q_a: central difference h = 1e-6 rad, error ~1e-9 N·m
    np.testing.assert_allclose(dV, s.G, rtol=0, atol=1e-8)


def test_yaml_side_file_gives_same_dynamics(five_bar, five_bar_yaml):
    """Same tree, loop given as Extended-URDF YAML (3d = point anchor): H, C,
    G equal to those of the URDF+ description to 1e-14 (identical
    arithmetic up to the anchor placement being composed differently)."""
    assert five_bar_yaml.actuated_joints == five_bar.actuated_joints
    for s in states(five_bar, 50):
        y = five_bar_yaml.state(s.q_a, s.v_a)
        for a, b in ((y.H, s.H), (y.C, s.C), (y.G, s.G)):
            assert np.abs(a - b).max() <= 1e-14 * max(1.0, np.abs(b).max())


def test_task_jacobian_against_forward_kinematics(closed_chain):
    """J_x = ∂x/∂q_a by central differences of FK, h = 1e-6: 1e-7 relative."""
    h = 1e-6
    for s in states(closed_chain, 10):
        J = kinematics.task_jacobian(s)
        cols = []
        for e in np.eye(closed_chain.n):
            xp = kinematics.task_pose(closed_chain.state(s.q_a + h * e, q_guess=s.q))
            xm = kinematics.task_pose(closed_chain.state(s.q_a - h * e, q_guess=s.q))
            cols.append((xp - xm) / (2 * h))
        J_fd = np.column_stack(cols)
        assert np.linalg.norm(J_fd - J) <= 1e-7 * np.linalg.norm(J)


@pytest.mark.parametrize("backend, solves", [("pinocchio", 1), ("compiled", 0)])
def test_one_closure_solve_per_state(five_bar, monkeypatch, backend, solves):
    """All queries of a State come from one closure solve: Pinocchio's, or
    the compiled library's (no Pinocchio solve at all)."""
    from prr_dyn.model import closure
    calls = []
    original = closure.solve
    monkeypatch.setattr(closure, "solve", lambda *a, **k: calls.append(1) or original(*a, **k))
    s = five_bar.state([0.05, -0.02], [0.1, 0.3], backend=backend)
    _ = (s.H, s.C, s.G, s.T, s.Tdot, s.K, s.Kdot, s.M, prr_dyn.forward_dynamics(s, [0.1, 0.0]),
         prr_dyn.inverse_dynamics(s, [0.0, 1.0]), kinematics.task_pose(s), kinematics.task_jacobian(s))
    assert len(calls) == solves


def test_pinocchio_constraint_models_agree(closed_chain):
    """The closures as Pinocchio PointAnchorConstraintModels: their residual
    is ours, p_succ − p_pred, expressed in the predecessor anchor frame
    (measured convention of pin 4.1), away from closure; and their Jacobian
    annihilates T on the constraint manifold (1e-12: round-off of K·T)."""
    from prr_dyn.model import closure
    mech = closed_chain
    data = mech.model.createData()
    for s in states(mech, 10):
        q_off = s.q.copy()
        q_off[mech.idx_p] += 0.01
        pin.forwardKinematics(mech.model, data, q_off)
        pin.computeJointJacobians(mech.model, data, q_off)
        pin.updateFramePlacements(mech.model, data)
        ours = closure.residual(mech, mech.model.createData(), q_off).reshape(-1, 3)
        for k, (cm, lf) in enumerate(zip(mech.constraint_models, mech.loop_frames, strict=True)):
            cd = cm.createData()
            cm.calc(mech.model, data, cd)
            R_pred = data.oMf[lf.pred_frame].rotation
            # 1e-15 m: both are differences of the same placements (≈ 0.1 m)
            np.testing.assert_allclose(cd.constraint_position_error, -R_pred.T @ ours[k], rtol=0, atol=1e-15)
        pin.forwardKinematics(mech.model, data, s.q)
        pin.computeJointJacobians(mech.model, data, s.q)
        for cm in mech.constraint_models:
            cd = cm.createData()
            cm.calc(mech.model, data, cd)
            assert np.abs(cm.jacobian(mech.model, data, cd) @ s.T).max() < 1e-12
