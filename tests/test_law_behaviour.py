"""Behaviour of the built-in control laws as they run: the compiled sample
laws (prr_dyn.control.laws) inside the compiled loop (``Simulator.run``),
and the compiled estimator update.

Every expected value here is derived by hand from the law's documented
equations and evaluated with Pinocchio's dynamics (``mech.state``: H, C, G
of the tree and the closure, not the symbolic layer) or from a physical
property of the closed loop. Nothing compares the compiled law with its
Python twin. Runs are short (≤ 0.4 s at 1 kHz) with exact sensors unless
the encoder is the subject.
"""
from __future__ import annotations

import numpy as np
import pytest

from prr_dyn.control import base, registry
from prr_dyn.model.kinematics import task_pose
from prr_dyn.reference import trajectory
from prr_dyn.simulation.simulator import PlantConfig, SensorConfig, Simulator
from prr_dyn.thesis import experiments
from prr_dyn.thesis import prr as prr_mod

DT = 1e-3
#: the model queries of the expected values: Pinocchio's algorithms, not the compiled back end
PIN = "pinocchio"


def matched(mech, sensors=None):
    """A plant equal to the controllers' model (no damping or friction), and its simulator."""
    from prr_dyn.model.friction import DriveFriction
    plant = PlantConfig.default(mech, friction=DriveFriction.make(mech.n, viscous=0.0, coulomb=0.0,
                                                                  static=0.0))
    return plant, Simulator(mech, plant, sensors or SensorConfig.exact(), dt=DT)


def controller(mech, plant, sim, ref, name, experiment=None, **options):
    model = base.ControllerModel(mech, plant.armature, resources=sim.res)
    ctx = base.ControllerContext(mech, model, DT, plant.force_limit, experiment, ref)
    return registry.make(name, ctx, **options)


def sliced(ref, k0, N):
    """Samples k0 … k0 + N − 1 of a reference (a run that starts in motion)."""
    s = slice(k0, k0 + N)
    return trajectory.Reference(ref.t[s] - ref.t[k0], ref.q[s], ref.dq[s], ref.ddq[s], ref.x[s],
                                ref.dx[s], ref.ddx[s], ref.Jp[s], ref.q_full[s], None)


def h_hat(mech, plant, q, v=None):
    """Ĥ = H + diag(armature), C, G of the controllers' model at (q, v), by Pinocchio."""
    s = mech.state(q, np.zeros(mech.n) if v is None else v, backend=PIN)
    return s.H + np.diag(plant.armature), s.C, s.G


@pytest.fixture(scope="module")
def line(prr):
    """ch4-line's reference (through the analytic IK (4.4))."""
    return experiments.setup("ch4-line", mech=prr)


# -- PID: gravity on the vertical five-bar is a constant disturbance -------------------

@pytest.fixture(scope="module")
def five_bar_hold(five_bar):
    """PID (ω = 60 rad/s) holding the five-bar's neutral pose against gravity for 0.4 s,
    with and without its integral term."""
    plant, sim = matched(five_bar)
    q0 = five_bar.neutral[five_bar.idx_qa]
    ref = trajectory.constant_reference(five_bar, q0, 401)
    out = {}
    for key, kw in (("pid", {}), ("pd", {"ki": 0.0})):
        ctrl = controller(five_bar, plant, sim, ref, "pid", bandwidth=60.0, **kw)
        out[key] = (ctrl, sim.run(ctrl, ref, progress=False))
    return q0, out


def test_pid_integral_removes_constant_disturbance(five_bar, five_bar_hold):
    """With K_i the steady error of a constant disturbance (gravity at a held pose,
    G = 0.22 N m here) is zero; the triple pole at −60 rad/s has decayed to
    e^{-24}·(polynomial) after 0.4 s, so 1 % of the PD's offset G/K_p is a loose bound."""
    q0, out = five_bar_hold
    ctrl, res = out["pid"]
    G = five_bar.state(q0, np.zeros(five_bar.n), backend=PIN).G
    assert np.all(np.abs(G) > 0.1)                  # the disturbance is there
    offset = np.abs(G / ctrl.kp)
    assert np.all(np.abs(q0 - res.q[-1]) < 1e-2 * offset)
    assert np.all(np.abs(res.q[-40:] - q0).max(axis=0) < 1e-2 * offset)   # settled, not passing through


def test_pid_proportional_gain_balances_gravity(five_bar, five_bar_hold):
    """Without K_i the loop settles where K_p e = G(q) (e = q_d − q): the
    statics of the held pose, G by Pinocchio at the final configuration.
    The PD on the coupled H (K_p = 3m̂ω², K_d = 3m̂ω, ω = 60 rad/s) has
    complex poles decaying at ≥ 1.3ω, so after 0.4 s e^{−30} of the
    transient is left; 1e-9 relative is round-off of the equilibrium."""
    q0, out = five_bar_hold
    ctrl, res = out["pd"]
    e = q0 - res.q[-1]
    G = five_bar.state(res.q[-1], np.zeros(five_bar.n), backend=PIN).G
    np.testing.assert_allclose(ctrl.kp * e, G, rtol=1e-9)
    assert np.all(np.sign(e) == np.sign(G))         # it sags the way gravity pulls


# -- CT on the matched plant --------------------------------------------------------------

def test_ct_regulates_as_its_linear_loop(prr):
    """On the matched plant, exact sensors, one joint displaced by 1 mm: the
    closed loop is ë + K_d ė + K_p e = 0 per joint (critically damped at ω):
    e(t) = e₀(1 + ωt)e^{−ωt} on the displaced joint, and the model's H
    decouples it from the others. ω = 40 rad/s, ωΔt = 0.04: the zero-order
    hold and the velocity estimate (a 200 Hz low-pass of a backward
    difference, lag ≈ 1.3 ms) delay the loop by ≈ 2 samples, a deviation
    ≤ 2ωΔt·max|ė/ω| = 2ωΔt e₀/e ≈ 0.03 e₀; 0.05 e₀ bounds it (a K_p off by
    2 moves the response by ~0.3 e₀). A law that left out H's off-diagonal
    terms (|H_ij/H_ii| ≈ 0.25 on the P-R-R) would couple the joints at that
    fraction of e₀; 1e-3 e₀ is two orders below."""
    plant, sim = matched(prr)
    q0 = prr.neutral[prr.idx_qa]
    ref = trajectory.constant_reference(prr, q0, 151)
    w, e0 = 40.0, 1e-3
    ctrl = controller(prr, plant, sim, ref, "ct", bandwidth=w)
    res = sim.run(ctrl, ref, q0=q0 + np.array([e0, 0.0, 0.0]), progress=False)
    t = res.t
    e = q0 - res.q
    expected = -e0 * (1 + w * t) * np.exp(-w * t)
    assert np.abs(e[:, 0] - expected).max() < 0.05 * e0
    assert np.abs(e[:, 1:]).max() < 1e-3 * e0       # decoupled by the model's H


def test_ct_tracks_to_the_zero_order_hold_floor(prr, line):
    """CT with the held-interval feed-forward on the matched plant, exact
    sensors, along ch4-line's first 0.3 s (acceleration and cruise). A held
    force realizes the interval's mean acceleration, so where q̈_d jumps by
    Δ at a fraction s of a sample the position misses by Δ s(1 − s) Δt²/2,
    at most Δ Δt²/8 (the zero-order-hold floor); the feedback removes it
    before the next switch. The bound is that floor plus 2 % for what the
    model frozen at t_k adds over the interval (Ĥ, Ĉ change along the path
    by O(q̇Δt/L) ≈ 1e-3 per sample at 0.16 m/s, L ~ 0.2 m). Without the
    feed-forward the error is ~q̈_d/ω² ≈ 1 mm. At the preset's tuned ω."""
    plant, sim = matched(prr)
    ref = line.reference.head(300)
    ctrl = controller(prr, plant, sim, ref, "ct", experiment=line.experiment)
    res = sim.run(ctrl, ref, progress=False)
    jump = np.abs(np.diff(ref.ddq, axis=0)).max()
    floor = jump * DT ** 2 / 8
    err = np.abs(ref.q - res.q).max()
    print(f"max |e| = {err:.4g} m, ZOH floor {floor:.4g} m")
    assert jump > 10.0                               # the path does switch its acceleration
    assert err <= 1.02 * floor


# -- the encoder ------------------------------------------------------------------------

def test_encoder_reads_the_nearest_count(prr, line):
    """With quantization δ and no noise the reading is the count nearest to
    the true position, y = δ·round(q/δ), so |y − q| ≤ δ/2 at every sample
    (a floor would give up to δ, biased by δ/2). 1e-9 δ: float round-off of
    q/δ (q ≤ 0.2 m, δ = 1.5 µm: |q/δ| ≤ 1.4e5, ulp 3e-11)."""
    d = 1.5e-6
    plant, sim = matched(prr, SensorConfig(resolution=d, noise_std=0.0))
    ref = line.reference.head(200)
    res = sim.run(controller(prr, plant, sim, ref, "pid"), ref, progress=False)
    assert np.abs(res.y - d * np.round(res.q / d)).max() <= 1e-9 * d
    assert np.abs(res.y - res.q).max() <= 0.5 * d * (1 + 1e-9)
    assert np.abs(np.diff(res.q[:, 0])).max() > 10 * d          # the joints move many counts


# -- the synchronized law (3.10) -----------------------------------------------------

def test_sync_coupling_of_a_disturbed_joint(prr, line):
    """A run that starts in ch4-line's cruise with joint 1 displaced by
    0.5 mm (at rest, exact sensors). At the first sample the estimators
    are at rest (ė̂ = 0, ė*̂ = 0, v̂ = 0), so (3.5)-(3.10) reduce to

        τ₀ = Ĥ(y₀) q̈_d,hold − (K_r Λ + K_e)(e₀ + Γ E₀),
        E₀ = (I − J_p(y₀) (J_p^d)⁻¹) q̇_d / max(‖I − J_p(y₀)(J_p^d)⁻¹‖∞, ζ)

    with e₀ = y₀ − q_d. Ĥ by Pinocchio, J_p by the thesis's analytic (4.7)
    at the forward kinematics of y₀. The coupling −(K_rΛ + K_e)ΓE₀ (run
    with Γ minus run with Γ = 0) acts on every joint, the undisturbed ones
    included. rtol 1e-8: both sides are the same closed-form expression
    evaluated two ways (Pinocchio/numpy against the compiled law), exact to
    round-off of a 3×3 solve; the coupling's sign or a factor 2 shows as 100 %."""
    st = line
    k0 = int(np.argmax(np.abs(st.reference.dq).max(axis=1)))       # full speed
    ref = sliced(st.reference, k0, 3)
    plant, sim = matched(prr)
    offset = np.array([0.5e-3, 0.0, 0.0])
    runs = {}
    for key, kw in (("sync", {}), ("gamma0", {"gamma": 0.0})):
        ctrl = controller(prr, plant, sim, ref, "sync", experiment=st.experiment, **kw)
        runs[key] = (ctrl, sim.run(ctrl, ref, q0=ref.q[0] + offset, progress=False))
    ctrl, res = runs["sync"]
    y0 = res.y[0]
    E0 = coupling_E(prr, y0, ref, 0, ctrl.zeta)
    e0 = y0 - ref.q[0]
    H, _, G = h_hat(prr, plant, y0)
    K = ctrl.kr @ np.diag(ctrl.lam) + ctrl.ke
    base_tau = H @ ref.ddq_hold[0] + G - K @ e0
    coupling = -K @ (ctrl.gamma * E0)
    scale = np.abs(base_tau).max()
    np.testing.assert_allclose(runs["gamma0"][1].tau_cmd[0], base_tau, rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(res.tau_cmd[0] - runs["gamma0"][1].tau_cmd[0], coupling, rtol=1e-8,
                               atol=1e-8 * np.abs(coupling).max())
    assert np.all(np.abs(coupling) > 1e-6 * scale)        # every joint, 100 × the tolerance
    assert np.all(np.abs(E0) > 0) and np.all(ctrl.gamma > 0)


# -- the A-S / adaptive estimator update (5.8)-(5.10), compiled ----------------------

def _bgf(n=3, g=3):
    from prr_dyn.control.laws.adaptive import bgf_function
    return bgf_function(n, g)


def _update(f, theta, Q, lam, Y, r, W, rhs, R, dt, lam0, k0, scale):
    g = theta.size
    out = f(theta, Q, lam, Y, r, W, rhs, R, dt, lam0, k0, np.full(g, -np.inf), np.full(g, np.inf),
            np.full(g, -np.inf), scale)
    return [np.asarray(o) for o in out]


def _grad(fun, x, h=1e-6):
    """Central finite-difference gradient (exact for the quadratics below up to round-off)."""
    out = np.zeros_like(x)
    for i in range(x.size):
        d = np.zeros_like(x)
        d[i] = h
        out[i] = (fun(x + d) - fun(x - d)) / (2 * h)
    return out


@pytest.fixture(scope="module")
def update_data():
    rng = np.random.default_rng(4)
    n, g = 3, 3
    A = rng.normal(size=(g, g))
    Q = A @ A.T + g * np.eye(g)
    return dict(theta=rng.uniform(1, 4, g), Q=Q, Y=rng.normal(size=(n, g)), r=rng.normal(size=n) * 1e-2,
                W=rng.normal(size=(n, g)), rhs=rng.normal(size=n), R=rng.uniform(0.5, 2, n),
                dt=1e-3, lam=8.0, lam0=10.0, k0=100.0)


def test_estimator_tracking_update_is_the_gradient_step(update_data):
    """Without prediction data (W = 0) the update is the explicit step of
    (5.8), θ̂⁺ − θ̂ = −Δt P̄ ∇_θ(r̄ᵀ Y θ), P̄ = S (e^{−λΔt} Q)⁻¹ S on the
    scaled parameters θ/s, the gradient by central differences. rtol 1e-7:
    the difference quotient of a linear function is exact up to round-off
    (h = 1e-6 on values O(1): ~1e-10 relative)."""
    d = update_data
    n, g = d["Y"].shape
    s = np.array([3.9, 0.32, 3.3])
    th, Qn, lam_n, pb, _ = _update(_bgf(n, g), d["theta"], d["Q"], d["lam"], d["Y"], d["r"],
                                   np.zeros((n, g)), np.zeros(n), d["R"], d["dt"], d["lam0"], d["k0"], s)
    S = np.diag(s)
    P = S @ np.linalg.inv(np.exp(-d["lam"] * d["dt"]) * d["Q"]) @ S
    grad = _grad(lambda x: d["r"] @ d["Y"] @ x, d["theta"])
    np.testing.assert_allclose(th.ravel() - d["theta"], -d["dt"] * P @ grad, rtol=1e-7)
    np.testing.assert_allclose(Qn, np.exp(-d["lam"] * d["dt"]) * d["Q"], rtol=1e-12)


def test_estimator_prediction_update_descends_its_error_gradient(update_data):
    """Without the tracking term (r̄ = 0) the update is the backward-Euler
    step of (5.8)-(5.9) (module docstring of control/adaptive.py, steps 2-3):
    Q⁺ = e^{−λΔt}Q + Δt WᵀRW and Q⁺(θ̂⁺ − θ̂) = −Δt ∇J(θ̂⁺), J(θ) =
    ½‖Wθ − (τ_f − w₀)‖²_R, the gradient by central differences at the new
    estimate; the prediction error decreases; the forgetting factor follows
    (5.10) with ‖Q⁺⁻¹‖∞. S = I. Tolerances as above (a quadratic's central
    difference is exact up to round-off)."""
    d = update_data
    n, g = d["W"].shape
    W, R, rhs = d["W"], d["R"], d["rhs"]
    th, Qn, lam_n, pb, _ = _update(_bgf(n, g), d["theta"], d["Q"], d["lam"], np.zeros((n, g)),
                                   np.zeros(n), W, rhs, R, d["dt"], d["lam0"], d["k0"], np.ones(g))
    th = th.ravel()
    Q_expected = np.exp(-d["lam"] * d["dt"]) * d["Q"] + d["dt"] * W.T @ np.diag(R) @ W
    np.testing.assert_allclose(Qn, Q_expected, rtol=1e-12)
    def J(x):
        return 0.5 * (W @ x - rhs) @ np.diag(R) @ (W @ x - rhs)
    np.testing.assert_allclose(Q_expected @ (th - d["theta"]), -d["dt"] * _grad(J, th), rtol=1e-7,
                               atol=1e-12)
    assert J(th) < J(d["theta"])
    P = np.linalg.inv(Q_expected)
    bound = np.abs(P).sum(axis=1).max()
    np.testing.assert_allclose(pb.item(), bound, rtol=1e-10)
    np.testing.assert_allclose(lam_n.item(), d["lam0"] * max(0.0, 1 - bound / d["k0"]), rtol=1e-10)


def coupling_E(prr, y, ref, k, zeta):
    """E of (3.5) at reading y against reference sample k, J_p by the analytic (4.7)."""
    geom = prr_mod.geometry(prr)
    Jp = prr_mod.jacobian_p(geom, task_pose(prr.state(y, np.zeros(3), backend=PIN)), q=y)
    Jpd = prr_mod.jacobian_p(geom, ref.x[k], q=ref.q[k])
    M = np.eye(3) - Jp @ np.linalg.inv(Jpd)
    return M @ ref.dq[k] / max(np.abs(M).sum(axis=1).max(), zeta)


@pytest.mark.parametrize("name", ["as", "adaptive"])
def test_first_estimator_update_of_a_run_is_the_tracking_gradient_step(prr, line, with_masses, name):
    """The compiled law's first sample of a run started in ch4-line's cruise,
    0.5 mm off on joint 1 (at rest, exact sensors, matched plant). Sample 0
    has no prediction data (W = 0), so (5.8) is the explicit tracking step
    θ̂₀ − θ̂(0) = −Δt P̄ Y_dᵀ r̄₀, P̄ = S (e^{−λ(0)Δt} Q(0))⁻¹ S, Q(0) = I/p₀,
    λ(0) from (5.10), r̄₀ = Λ e*₀ (ė̂ = 0), e*₀ = e₀ + Γ E₀. Y_dᵀ r̄₀ is the
    gradient over θ of r̄₀ᵀ τ_d(θ), τ_d = H(y₀) q̈_d + C(y₀, q̇_d) q̇_d + G of
    the mechanism *with those masses* (Pinocchio on an edited URDF: no
    regressor, no symbolic layer), a difference per unit mass — exact, τ_d
    being affine in the masses. rtol 1e-6: the mass differences of 1 kg
    cancel the fixed part of H (O(10 kg)) to ~1e-15 relative, and the
    edited URDF's masses are printed to 17 digits."""
    from prr_dyn.identification.parameters import THESIS_GROUPS
    k0 = int(np.argmax(np.abs(line.reference.dq).max(axis=1)))
    ref = sliced(line.reference, k0, 2)
    plant, sim = matched(prr)
    ctrl = controller(prr, plant, sim, ref, name, experiment=line.experiment)
    res = sim.run(ctrl, ref, q0=ref.q[0] + np.array([0.5e-3, 0.0, 0.0]), progress=False)
    est = ctrl.estimator
    theta0 = est.theta0
    y0 = res.y[0]
    e0 = y0 - ref.q[0]
    rbar = ctrl.lam * (e0 + ctrl.gamma * coupling_E(prr, y0, ref, 0, ctrl.zeta))

    def tau_d(theta):
        masses = {link: m for (group, links), m in zip(THESIS_GROUPS.items(), theta, strict=True) for link in links}
        s = with_masses("prr", masses).state(y0, ref.dq[0])
        return s.H @ ref.ddq_hold[0] + s.C @ ref.dq[0] + s.G
    base_tau = tau_d(theta0)
    grad = np.array([rbar @ (tau_d(theta0 + e) - base_tau) for e in np.eye(3)])
    lam = est.lambda0 * max(0.0, 1 - est.p0 / est.k0)
    S = np.diag(est.scale)
    P = S @ np.linalg.inv(np.exp(-lam * DT) * np.eye(3) / est.p0) @ S
    step = ctrl.history["theta_hat"][0] - theta0
    assert np.abs(step).max() > 1e-9                         # kg: the estimate moves
    np.testing.assert_allclose(step, -DT * P @ grad, rtol=1e-6)


# -- C-S: the discrete K̄*_d and the computed-torque outer loop (6.21) -------------------

def test_cs_realization_and_outer_loop(prr):
    """C-S on ch6-step from a 0.3 mm offset on joint 1, matched plant, exact
    sensors, first 6 samples: τ_k = Ĥ(y_k)(q̈_d,hold + v_k) + Ĉ(y_k, v̂_k)v̂_k
    + Ĝ, v_k = C x_k + D [e_k; −ė̂_k], x_{k+1} = A x_k + B [e_k; −ė̂_k],
    x₀ = 0, e = y − q_d, with ė̂ and v̂ the documented velocity estimator
    (control/base.py: α = e^{−2π·200 Hz·Δt}, started at rest) applied to the
    readings by hand, and Ĥ, Ĉ, Ĝ by Pinocchio. rtol 1e-8 of the largest
    force: round-off of the same expressions evaluated two ways."""
    st = experiments.setup("ch6-step", mech=prr)
    plant = st.plant                   # the design's plant; τ_cmd depends on the readings only
    sim = Simulator(prr, plant, SensorConfig.exact(), dt=DT)
    ref = st.reference.head(6)
    # the design reads the whole reference (its step size and duration); the run is its head
    ctrl = controller(prr, plant, sim, st.reference, "cs", experiment=st.experiment)
    res = sim.run(ctrl, ref, q0=ref.q[0] + np.array([0.3e-3, 0.0, 0.0]), progress=False)
    Kd = ctrl.Kd
    alpha = np.exp(-2 * np.pi * base.DEFAULT_VELOCITY_CUTOFF_HZ * DT)
    x = np.zeros(Kd.nx)
    de = np.zeros(3)
    v_hat = np.zeros(3)
    expected = []
    for k in range(len(ref)):
        y = res.y[k]
        e = y - ref.q[k]
        if k:
            de = alpha * de + (1 - alpha) / DT * (e - (res.y[k - 1] - ref.q[k - 1]))
            v_hat = alpha * v_hat + (1 - alpha) / DT * (y - res.y[k - 1])
        u = np.concatenate([e, de])        # [e; −ė̂] of e = q_d − y is [y − q_d; d(y − q_d)/dt]
        v = Kd.C @ x + Kd.D @ u
        x = Kd.A @ x + Kd.B @ u
        H, C, G = h_hat(prr, plant, y, v_hat)
        expected.append(H @ (ref.ddq_hold[k] + v) + C @ v_hat + G)
    expected = np.array(expected)
    assert np.abs(expected[1:] - expected[0]).max() > 1e-3 * np.abs(expected).max()   # the state acts
    np.testing.assert_allclose(res.tau_cmd[:len(ref)], expected, rtol=0,
                               atol=1e-8 * np.abs(expected).max())
