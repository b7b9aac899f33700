"""Ball joints (Pinocchio's spherical joint, nq = 4 ≠ nv = 3) in the symbolic
layer: the tree on the configuration Lie group against Pinocchio, the
reduced model and the compiled queries of a collection model with a ball
joint against the Pinocchio back end, the skew-symmetry property on the
compiled back end, and the plant step (closure on the group every RK4
stage) against an RK4 of Pinocchio's dynamics.

Tolerances. Every quantity compared is a sum of O(nv) products of O(1)
numbers (unit-scale inertias and lengths): round-off is ~1e-15 times the
largest entry, so 1e-12 relative leaves three orders of margin and still
fails for any wrong term (a missing so(3) term changes C by O(1)).
The closure residuals are the solve's own tolerance, 1e-14 m per metre of
characteristic length (:data:`prr_dyn.model.closure.CLOSURE_TOLERANCE`),
which 1e-12 bounds.
"""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import prr_dyn
from prr_dyn.model import properties
from prr_dyn.model.state import forward_dynamics
from prr_dyn.symbolic import lie, placements, reduced, step, tree

ROOT = Path(__file__).parent / "data" / "example_parallel_robots"
RTOL = 1e-12          # round-off of O(nv)-term sums, module docstring
CLOSED = 1e-12        # closure residual (m), module docstring


def _rel(a, b) -> float:
    b = np.asarray(b, float)
    a = np.asarray(a, float).reshape(b.shape)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1.0))


@pytest.fixture(scope="module")
def ball_tree():
    """A branching tree with two balls, a revolute, a prismatic and armature."""
    rng = np.random.default_rng(1)
    model = pin.Model()

    def add(parent, joint, name):
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        j = model.addJoint(parent, joint, placement, name)
        model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
        return j

    b1 = add(0, pin.JointModelSpherical(), "ball_1")
    r2 = add(b1, pin.JointModelRX(), "hinge")
    add(r2, pin.JointModelSpherical(), "ball_2")
    add(b1, pin.JointModelPY(), "slide")
    model.armature[:] = rng.uniform(0.0, 1.0, model.nv)
    return model


def _samples(model, k, seed=2):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        yield (pin.integrate(model, pin.neutral(model), rng.normal(size=model.nv)),
               rng.normal(size=model.nv), rng.normal(size=model.nv))


def test_tree_on_the_lie_group_equals_pinocchio(ball_tree):
    """RNEA, M, C (Pinocchio's computeCoriolisMatrix: the Christoffel form
    with the so(3) structure constants), g and the joint placements."""
    model, data = ball_tree, ball_tree.createData()
    assert (model.nq, model.nv) == (10, 8)
    tf = tree.tree_functions(model)
    for q, v, a in _samples(model, 3):
        assert _rel(tf.rnea(q, v, a, tf.pi0), pin.rnea(model, data, q, v, a)) <= RTOL
        M = pin.crba(model, data, q)
        assert _rel(tf.M(q, tf.pi0), np.triu(M) + np.triu(M, 1).T) <= RTOL
        assert _rel(tf.C(q, v, tf.pi0), pin.computeCoriolisMatrix(model, data, q, v)) <= RTOL
        assert _rel(tf.g(q, tf.pi0), pin.computeGeneralizedGravity(model, data, q)) <= RTOL
        oMi = placements.joint_placements(model, q)
        pin.forwardKinematics(model, data, q)
        for i in range(1, model.njoints):
            assert _rel(oMi[i][0], data.oMi[i].rotation) <= RTOL
            assert _rel(oMi[i][1], data.oMi[i].translation) <= RTOL


def test_group_operations_equal_pinocchio(ball_tree):
    """q ⊕ δ, the tangent Jacobian and its rate along v against
    pin.integrate and the LOCAL_WORLD_ALIGNED joint Jacobian and its time
    variation (the last joint's origin)."""
    model, data = ball_tree, ball_tree.createData()
    q_s, d_s, v_s = ca.SX.sym("q", model.nq), ca.SX.sym("d", model.nv), ca.SX.sym("v", model.nv)
    integ = ca.Function("integrate", [q_s, d_s], [lie.integrate(model, q_s, d_s)])
    p = placements.joint_placements(model, q_s)[-1][1]
    J = lie.tangent_jacobian(model, p, q_s)
    jac = ca.Function("J", [q_s, v_s], [J, lie.rate(model, J, q_s, v_s)])
    j = model.njoints - 1
    for q, v, d in _samples(model, 3):
        assert _rel(integ(q, d), pin.integrate(model, q, d)) <= RTOL
        Jq, Jdot = jac(q, v)
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        lwa = pin.LOCAL_WORLD_ALIGNED
        assert _rel(Jq, pin.getJointJacobian(model, data, j, lwa)[:3]) <= RTOL
        assert _rel(Jdot, pin.getJointJacobianTimeVariation(model, data, j, lwa)[:3]) <= RTOL


@pytest.fixture(scope="module")
def five_bar_ball():
    """The collection's five-bar with a 6d loop whose cut is a ball joint
    (three concurrent revolutes merged): nq = 9, nv = 8, two motors."""
    mech = prr_dyn.load(ROOT / "5bar_linkage_iso6d" / "robot.urdf", ROOT / "5bar_linkage_iso6d" / "robot.yaml")
    assert mech.model.nq == mech.model.nv + 1
    return mech


def _actuated_samples(mech, k, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(k):
        yield mech.neutral[mech.idx_qa] + rng.uniform(-0.1, 0.1, mech.n), rng.normal(size=mech.n)


def test_reduced_functions_equal_the_pinocchio_back_end(five_bar_ball):
    """closure (on the group), K, T, Ṫ, H, C, G and the regressor forms."""
    mech = five_bar_ball
    f = reduced.reduced_functions(mech)
    rng = np.random.default_rng(4)
    for q_a, v_a in _actuated_samples(mech, 3):
        ref = mech.state(q_a, v_a, backend="pinocchio")
        q, residual, ok = f.closure(q_a, mech.neutral)
        q = np.array(q).ravel()
        assert ok == 1 and np.abs(np.array(residual)).max() <= CLOSED
        assert np.abs(pin.difference(mech.model, q, ref.q)).max() <= CLOSED
        assert _rel(f.K(q), ref.K) <= RTOL
        T, Tdot = f.T(q, v_a)
        assert _rel(T, ref.T) <= RTOL and _rel(Tdot, ref.Tdot) <= RTOL
        H, C, G = f.hcg(q, v_a)
        assert _rel(H, ref.H) <= RTOL and _rel(C, ref.C) <= RTOL and _rel(G, ref.G) <= RTOL
        u, du = rng.normal(size=mech.n), rng.normal(size=mech.n)
        pi = f.pi
        assert _rel(np.array(f.Y_slotine_li(q, v_a, u, du)) @ pi, ref.H @ du + ref.C @ u + ref.G) <= RTOL
        assert _rel(np.array(f.Y_momentum(q, v_a)) @ pi, ref.H @ v_a) <= RTOL
        assert _rel(np.array(f.Y_momentum_bias(q, v_a)) @ pi, ref.G - ref.C.T @ v_a) <= RTOL


def test_compiled_queries_equal_pinocchio_and_pass_the_properties(five_bar_ball):
    """The compiled back end at several assembled configurations; the
    skew-symmetry of Ḣ − 2C (finite differences of H along the motion) and
    the other property checks on it."""
    mech = five_bar_ball
    for q_a, v_a in _actuated_samples(mech, 3, seed=5):
        got = mech.state(q_a, v_a, backend="compiled")
        assert got.backend in ("compiled", "vm")
        ref = mech.state(q_a, v_a, backend="pinocchio")
        assert np.abs(pin.difference(mech.model, got.q, ref.q)).max() <= CLOSED
        for k in ("T", "Tdot", "H", "C", "G"):
            assert _rel(getattr(got, k), getattr(ref, k)) <= RTOL, k
    check = properties.run(mech, samples=2)
    failed = {k: check.values[k] for k, ok in check.verdicts().items() if not ok}
    assert check.passed, failed


def test_plant_step_closes_and_equals_pinocchio_rk4(five_bar_ball):
    """Ten 1 ms plant steps (RK4, the closure solved on the group at every
    stage; CasADi's VM, no compile) against the same RK4 on Pinocchio's
    dynamics: equal to round-off, closed to the solve's tolerance, and
    every ball quaternion of unit norm; the plant's closure with
    calibration errors γ closes too."""
    mech = five_bar_ball
    fns = step.step_functions(mech)
    n, h = mech.n, 1e-3
    q_a, v_a = next(_actuated_samples(mech, 1, seed=6))
    tau = np.random.default_rng(7).normal(size=n) * 0.1
    start = mech.state(q_a, v_a, backend="pinocchio")
    guess = start.q
    pi = tree.pi0(mech.model)
    zeros = np.zeros(n)
    fric = np.zeros(len(step.FRICTION_FIELDS) * n)
    fric[4 * n:] = 1.0                       # smoothing ε > 0 with zero forces: no friction
    gamma = np.zeros(fns.plant_phi.size1_in(1))

    def fd(qa, va, g):
        s = mech.state(qa, va, g, backend="pinocchio")
        return va, forward_dynamics(s, tau), s.q

    qa_r, va_r, g_r = q_a.copy(), v_a.copy(), guess.copy()
    qa_s, va_s, g_s = q_a.copy(), v_a.copy(), guess.copy()
    for _ in range(10):
        k1 = fd(qa_r, va_r, g_r)
        k2 = fd(qa_r + h / 2 * k1[0], va_r + h / 2 * k1[1], k1[2])
        k3 = fd(qa_r + h / 2 * k2[0], va_r + h / 2 * k2[1], k2[2])
        k4 = fd(qa_r + h * k3[0], va_r + h * k3[1], k3[2])
        qa_r = qa_r + h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        va_r = va_r + h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        g_r = k4[2]
        out = fns.step(qa_s, va_s, g_s, tau, pi, zeros, fric, h, zeros, 0.0, gamma)
        qa_s, va_s, g_s = (np.array(out[k]).ravel() for k in range(3))
        assert float(out[3]) <= CLOSED and float(out[5]) == 1.0
    assert _rel(qa_s, qa_r) <= RTOL and _rel(va_s, va_r) <= RTOL
    assert np.abs(va_s - v_a).max() > 1e-3                  # it did move
    for iq, _ in lie.balls(mech.model):
        assert abs(np.linalg.norm(g_s[iq:iq + 4]) - 1) <= 1e-15 * 4
    # calibration errors γ (0.1 mm, 1 mrad on the modelled entries): the plant's
    # closure on the group still closes its perturbed loop
    from prr_dyn.model.geometry import layout
    active = layout(mech).active
    gamma = np.where(active, np.random.default_rng(8).uniform(-1e-4, 1e-4, active.size), 0.0)
    q, residual, ok = fns.plant_closure(q_a, guess, gamma)
    assert float(ok) == 1.0 and float(fns.plant_phi(q, gamma)) <= CLOSED
    assert np.abs(np.array(q).ravel() - guess).max() > 1e-6          # γ moved the closed q
