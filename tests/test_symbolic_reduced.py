"""prr_dyn.symbolic.reduced against the numeric State (Pinocchio, the reference).

Tolerances are relative to the Frobenius norm of the reference at each state
(per-entry relative error is meaningless for entries that cancel to ~0).
"""
import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import prr_dyn
from prr_dyn.errors import ClosureError
from prr_dyn.model import closure
from prr_dyn.symbolic import reduced

N_STATES = 100

#: Both sides are float64 evaluations of the same O(10³)-flop expressions
#: (FK, a 2×2-4×4 solve, RNEA), differing in order of operations and in the
#: solver (symbolic QR vs LAPACK SVD); K_p has condition ≲ 1e2 at the sampled
#: states, so the difference is ≲ 1e2·100 eps ≈ 2e-12 at worst, measured ≤ 5e-15.
RTOL = 1e-12


#: states per spatial built-in (building their symbolic functions, ~3-5 s
#: per mechanism, dominates); their K_p condition at sampled states is ≤ 45
#: (Delta) and ≤ 13 (Stewart), within the ≲ 1e2 the tolerance assumes
N_STATES_SPATIAL = 4


@pytest.fixture(scope="module", params=["five_bar", "prr", "stewart", "delta"])
def case(request, symbolic_case):
    """(mech, functions, states, qdd): functions built once per mechanism."""
    spatial = request.param in ("stewart", "delta")
    return symbolic_case(request.param, N_STATES_SPATIAL if spatial else N_STATES)


def _rel(x, ref):
    ref = np.array(ref, float)
    x = np.array(x, float).reshape(ref.shape)
    scale = np.linalg.norm(ref)
    return np.linalg.norm(x - ref) / scale if scale > 0 else np.linalg.norm(x)


def _pin_reduced_regressor(mech, s, qdd):
    """Reference Y_red = Tᵀ · computeJointTorqueRegressor(q, T q̇, T q̈ + Ṫ q̇)."""
    a = s.T @ qdd + s.Tdot @ s.v_a
    return s.T.T @ pin.computeJointTorqueRegressor(mech.model, mech.model.createData(), s.q, s.v, a)


def test_dropped_rows_are_identically_zero(case):
    mech, F, states, _ = case
    dropped = sorted(set(range(len(mech.loop_of_row))) - set(F.rows.tolist()))
    for s in states[:10]:
        assert np.abs(s.K[dropped]).max(initial=0.0) == 0.0
    assert len(F.rows) >= mech.n_p


def test_phi_and_K_equal_closure_module(case):
    mech, F, states, _ = case
    data = mech.model.createData()
    rng = np.random.default_rng(1)
    for _ in range(20):   # off the constraint manifold too
        q = mech.neutral + rng.uniform(-0.2, 0.2, mech.model.nv)
        r = closure.residual(mech, data, q)
        assert np.abs(np.array(F.phi(q)).ravel() - r).max() <= 1e-15   # m: a few ulps of 0.1 m
        pin.computeJointJacobians(mech.model, data, q)
        pin.updateFramePlacements(mech.model, data)
        assert _rel(F.K(q), closure.jacobian(mech, data)) <= RTOL


def test_T_and_Tdot(case):
    mech, F, states, _ = case
    wT = wTd = 0.0
    for s in states:
        T, Td = F.T(s.q, s.v_a)
        wT, wTd = max(wT, _rel(T, s.T)), max(wTd, _rel(Td, s.Tdot))
    assert wT <= RTOL and wTd <= RTOL


def test_hcg(case):
    mech, F, states, _ = case
    worst = np.zeros(3)
    for s in states:
        H, C, G = F.hcg(s.q, s.v_a)
        assert np.array_equal(np.array(H), np.array(H).T)      # symmetric by construction
        worst = np.maximum(worst, [_rel(H, s.H), _rel(C, s.C), _rel(G, s.G)])
    assert np.all(worst <= RTOL), worst


@pytest.mark.parametrize("name", ["five_bar", "prr"])
def test_gravity_is_the_gradient_of_the_potential_energy(symbolic_case, name):
    """G(q_a) = ∂U/∂q_a along the closed chain, U = Σ m_i g·c_i by
    Pinocchio's computePotentialEnergy at the closed configuration, the
    gradient by central differences (h = 1e-6: truncation h²·U‴ ~ 1e-12 N m,
    round-off eps·U/h ~ 1e-10 N m; 1e-8 absolute bounds both). The five-bar
    moves in the vertical plane (G ≠ 0), the P-R-R in a horizontal one (G = 0)."""
    mech, F, states, _ = symbolic_case(name, N_STATES)
    data = mech.model.createData()

    def U(q_a, guess):
        return pin.computePotentialEnergy(mech.model, data, mech.state(q_a, q_guess=guess, backend="pinocchio").q)
    h = 1e-6
    norms = []
    for s in states[:5]:
        G = np.array(F.hcg(s.q, s.v_a)[2], float).ravel()
        grad = np.array([(U(s.q_a + h * e, s.q) - U(s.q_a - h * e, s.q)) / (2 * h)
                         for e in np.eye(mech.n)])
        np.testing.assert_allclose(G, grad, rtol=0, atol=1e-8)
        norms.append(np.linalg.norm(G))
    if name == "five_bar":
        assert min(norms) > 1e-2
    else:
        assert max(norms) <= 1e-12


def test_regressor_against_pinocchio(case):
    mech, F, states, qdd = case
    worst = max(_rel(F.Y(s.q, s.v_a, a), _pin_reduced_regressor(mech, s, a))
                for s, a in zip(states, qdd, strict=True))
    assert worst <= RTOL


def test_regressor_times_pi_is_inverse_dynamics(case):
    mech, F, states, qdd = case
    worst_Y = worst_id = 0.0
    for s, a in zip(states, qdd, strict=True):
        tau = prr_dyn.inverse_dynamics(s, a)
        worst_Y = max(worst_Y, _rel(np.array(F.Y(s.q, s.v_a, a)) @ F.pi, tau))
        worst_id = max(worst_id, _rel(F.inverse_dynamics(s.q, s.v_a, a), tau))
    assert worst_Y <= RTOL and worst_id <= RTOL


def test_slotine_li_with_u_equal_velocity_is_Y(case):
    mech, F, states, qdd = case
    worst = max(_rel(F.Y_slotine_li(s.q, s.v_a, s.v_a, a), F.Y(s.q, s.v_a, a))
                for s, a in zip(states, qdd, strict=True))
    assert worst <= RTOL


def test_slotine_li_is_H_du_plus_C_u_plus_G(case):
    """Y_SL π = H u̇ + C(q, q̇) u + G with u ≠ q̇ (the form (5.7) needs)."""
    mech, F, states, qdd = case
    rng = np.random.default_rng(2)
    worst = 0.0
    for s, a in zip(states, qdd, strict=True):
        u = rng.normal(size=mech.n) * 0.2
        ref = s.H @ a + s.C @ u + s.G
        worst = max(worst, _rel(np.array(F.Y_slotine_li(s.q, s.v_a, u, a)) @ F.pi, ref))
    assert worst <= RTOL


def test_momentum_regressors(case):
    """Y_p π = H q̇_a and Y_b π = G − Cᵀ q̇_a (the momentum form of (2.7))."""
    mech, F, states, _ = case
    wp = wb = 0.0
    for s in states:
        wp = max(wp, _rel(np.array(F.Y_momentum(s.q, s.v_a)) @ F.pi, s.H @ s.v_a))
        wb = max(wb, _rel(np.array(F.Y_momentum_bias(s.q, s.v_a)) @ F.pi, s.G - s.C.T @ s.v_a))
    assert wp <= RTOL and wb <= RTOL


def test_forward_dynamics(case):
    """Inverts inverse dynamics. Tolerance 1e-10: q̈ = H⁻¹(...) amplifies the
    1e-16 round-off of τ by cond(H) ≤ 1e4 at the sampled states (measured ≤ 2e-13)."""
    mech, F, states, qdd = case
    worst = max(_rel(F.forward_dynamics(s.q, s.v_a, prr_dyn.inverse_dynamics(s, a)), a)
                for s, a in zip(states, qdd, strict=True))
    assert worst <= 1e-10


def test_closure_solve(case):
    """Unrolled Newton from the neutral configuration (cold) and from a
    neighbouring state (warm). q agrees with closure.solve to 1e-12 rad | m:
    both stop at |Φ| ≤ 1e-14 m, amplified by ‖K_p⁻¹‖ ≲ 1e2 rad/m."""
    mech, F, states, _ = case
    prev = mech.neutral
    for s in states:
        for guess in (mech.neutral, prev):
            q, r, ok = F.closure(s.q_a, guess)
            assert float(ok) == 1.0
            assert np.abs(np.array(r)).max() <= F.tolerance
            assert np.abs(np.array(q).ravel() - s.q).max() <= 1e-12
        prev = s.q


def test_closure_reports_failure(case):
    """Where closure.solve fails (outside the workspace) the flag is 0 and
    the residual is returned."""
    mech, F, _, _ = case
    rng = np.random.default_rng(9)
    for _ in range(200):
        q_a = mech.neutral[mech.idx_a] + rng.uniform(-3, 3, mech.n)
        try:
            mech.state(q_a)
        except ClosureError:
            break
    else:       # every built-in has unreachable actuated coordinates within ±3 of neutral
        pytest.fail("no unreachable actuated coordinates found")
    q, r, ok = F.closure(q_a, mech.neutral)
    assert float(ok) == 0.0
    assert np.abs(np.array(r)).max() > F.tolerance


def test_unrolled_closure_equals_rootfinder(case):
    """The unrolled variant (fixed 8 steps) reaches the same q (both at
    |Φ| ≤ 1e-14 m, amplified by ‖K_p⁻¹‖ ≲ 1e2)."""
    mech, F, states, _ = case
    U = reduced.reduced_functions(mech, newton_iterations=8, closure_method="unrolled")
    assert U.closure.is_a("SXFunction")
    for s in states[:20]:
        q, r, ok = U.closure(s.q_a, mech.neutral)
        assert float(ok) == 1.0
        assert np.abs(np.array(q).ravel() - np.array(F.closure(s.q_a, mech.neutral)[0]).ravel()).max() <= 1e-12
    with pytest.raises(prr_dyn.errors.InputValueError):
        reduced.reduced_functions(mech, closure_method="bisection")


def test_named_inputs_and_outputs(case):
    _, F, _, _ = case
    assert F.hcg.name_in() == ["q", "dq_a"] and F.hcg.name_out() == ["H", "C", "G"]
    assert F.Y_slotine_li.name_in() == ["q", "dq_a", "u", "du"]
    assert F.closure.name_out() == ["q", "residual", "converged"]
    for name, f in F.functions().items():
        assert f.name() == name


def test_log3_matches_pinocchio():
    rng = np.random.default_rng(4)
    R = ca.SX.sym("R", 3, 3)
    f = ca.Function("log3", [R], [reduced.log3(R)])
    for scale in (1e-9, 1e-5, 1e-3, 0.1, 1.0, 3.0):
        for _ in range(5):
            w = rng.normal(size=3)
            w *= scale / np.linalg.norm(w)
            Rm = pin.exp3(w)
            assert np.abs(np.array(f(Rm)).ravel() - pin.log3(Rm)).max() <= 1e-15 * max(1, scale) * 10


def test_log3_derivatives_finite_at_identity():
    """K̇ of a frame closure takes second derivatives of log₃ at R ≈ I."""
    x = ca.SX.sym("x", 3)
    R = ca.SX.eye(3) + ca.skew(x)                  # first order is enough here
    H = ca.Function("h", [x], [ca.hessian(reduced.log3(R)[0] + reduced.log3(R)[1], x)[0]])
    assert np.all(np.isfinite(np.array(H(np.zeros(3)))))


def test_reduced_functions_come_from_the_cache(monkeypatch, tmp_path):
    """Built once, serialized; a second call (or process) deserializes the
    same functions (bitwise-equal outputs) without building."""
    mech = prr_dyn.load("five_bar")
    monkeypatch.setenv("PRR_DYN_CACHE", str(tmp_path))
    F = reduced.reduced_functions(mech)
    monkeypatch.setattr(reduced, "_build", lambda *a: pytest.fail("rebuilt"))
    G = reduced.reduced_functions(mech)
    np.testing.assert_array_equal(G.pi, F.pi)
    np.testing.assert_array_equal(G.rows, F.rows)
    assert G.tolerance == F.tolerance
    rng = np.random.default_rng(3)
    for name in F.names:
        f, g = getattr(F, name), getattr(G, name)
        args = [rng.normal(size=f.size_in(i)) for i in range(f.n_in())]
        for a, b in zip(f.call(args), g.call(args), strict=True):
            np.testing.assert_array_equal(np.array(a), np.array(b))
