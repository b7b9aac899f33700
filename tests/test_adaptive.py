"""Adaptive synchronized (A-S) control (5.7)-(5.10) and its estimator."""
from __future__ import annotations


import numpy as np
import pytest

from prr_dyn.thesis import experiments
from prr_dyn.thesis import reproduce
from prr_dyn.simulation import trajectory
from prr_dyn.control import base, registry
from prr_dyn.control.adaptive import THETA0, BGFEstimator
from prr_dyn.identification.parameters import thesis_set
from prr_dyn.simulation.runner import simulate
from prr_dyn.simulation.simulator import PlantConfig, SensorConfig, Simulator

from test_synchronized import PLAIN, fine_setup, run_from_offset, true_errors

TRUE = np.array([4.045, 0.363, 3.512])      # the URDF's masses = the plant's (no payload)


def test_lyapunov_512_non_increasing_gamma_zero(prr):
    """Γ = 0 (`adaptive`), plant structure = model (no damping), exact
    measurements, 5 kHz, θ̂(0) = (3.90, 0.32, 3.3) kg, ch5-line's path and a
    joint offset: V (5.12) = ½[r̄ᵀHr̄ + θ̃ᵀP̄⁻¹θ̃ + e*ᵀK_e e*] never rises by more
    than 1e-4 V(0) per step and decays."""
    st = fine_setup(prr, "ch5-line", duration=0.2)
    res, ctrl, _ = run_from_offset(prr, st, "adaptive", **PLAIN)
    g = ctrl.gains()
    err = true_errors(prr, res, st.reference, g)
    h = ctrl.history
    th = h["theta_hat"] - TRUE
    ke = np.asarray(g["ke_N_per_m"])
    r, es = err["r"], err["estar"]
    V = 0.5 * (np.einsum("ki,kij,kj->k", r, err["H"], r) + np.einsum("ki,kij,kj->k", th, h["Q"], th)
               + np.einsum("ki,i,ki->k", es, ke, es))
    dV = np.diff(V)
    print(f"V(0) = {V[0]:.3g} J, max step increase {dV.max():.3g} J, V(end)/V(0) = {V[-1] / V[0]:.3g}")
    assert dV.max() <= 1e-4 * V[0], (dV.max(), V[0])
    assert V[-1] < 0.5 * V[0]


@pytest.fixture(scope="module")
def excitation_run(prr):
    """A-S on the 6 s multi-sine (reproduce.EXCITATION), plant = model
    structure (no damping), exact measurements."""
    st = reproduce.excitation_setup(prr, duration=6.0, plant=PlantConfig.default(prr, damping=0.0))
    return simulate("excitation", "as", setup=st, sensors=SensorConfig.exact())


def test_errors_converge_on_exciting_trajectory(excitation_run, prr):
    """e, ε, e* → 0: their max over the last second ≤ 20 % of that over the
    first (what is left is the 1 kHz discretization floor, ~0.2 µm)."""
    run = excitation_run
    g = run.controller.gains()
    err = true_errors(prr, run.result, run.setup.reference, g)
    t = run.result.t
    first, last = t <= 1.0, t >= t[-1] - 1.0
    for key in ("e", "eps", "estar"):
        a, b = np.abs(err[key][first]).max(), np.abs(err[key][last]).max()
        print(f"max |{key}|: first s {a:.3g}, last s {b:.3g}")
        assert b <= 0.2 * a, (key, a, b)


def test_estimates_converge_to_true_masses(excitation_run):
    """Matched structure, exact measurements: θ̂ → θ within 0.5 % (each mass)."""
    th = excitation_run.controller.theta_hat
    s = excitation_run.summary
    assert set(s["theta_hat"]) == {"m_platform", "m_link", "m_bracket"}
    np.testing.assert_allclose([s["theta_true"][k] for k in ("m_platform", "m_link", "m_bracket")],
                               TRUE, rtol=1e-12)
    err = 100 * (th - TRUE) / TRUE
    print(f"theta_hat {th} kg, error {err} %")
    assert np.abs(err).max() <= 0.5, err


def test_P_positive_definite_and_bounded_through_long_dwell(prr):
    """No excitation: 8 s at rest (default sensors: encoder noise only), after
    a 5 s estimator-only dwell of 10⁵ steps: P̄ stays symmetric positive
    definite, ‖P̄‖₂ < k₀ (and ≤ ‖P̄‖∞), and the forgetting stops as ‖P̄‖∞
    (the bound (5.10) is evaluated with) → k₀."""
    est = BGFEstimator(THETA0, p0=10.0, k0=100.0, lambda0=10.0, dt=1e-3)
    for _ in range(100_000):
        est.update()
    ev = np.linalg.eigvalsh(est.P)
    assert ev[0] > 0 and est.p_norm < est.k0 and est.p_norm > 0.999 * est.k0
    np.testing.assert_allclose(est.theta, THETA0)
    mech = prr
    st = experiments.setup("ch5-line", mech=mech)
    ref = trajectory.constant_reference(mech, st.reference.q[-1], 8001)
    sim = Simulator(mech, st.plant, SensorConfig(), dt=1e-3)
    model = base.ControllerModel(mech, st.plant.armature, resources=sim.res)
    ctx = base.ControllerContext(mech, model, 1e-3, st.plant.force_limit, None, ref)
    ctrl = registry.make("as", ctx)
    sim.run(ctrl, ref, progress=False)
    h = ctrl.history
    assert np.all(h["P_min_eig"] > 0)
    assert np.all(h["P_norm"] <= h["P_bound"] * (1 + 1e-12))  # ‖P̄‖₂ ≤ ‖P̄‖∞ (round-off of eigvalsh)
    assert np.all(h["P_norm"] < ctrl.k0)     # the guarantee; ‖P̄‖∞ itself may pass k₀ slightly
    assert h["P_bound"][-1] > 0.99 * ctrl.k0 and h["forgetting"][-1] < 0.01 * ctrl.lambda0
    Q = h["Q"]
    np.testing.assert_allclose(Q, np.transpose(Q, (0, 2, 1)), atol=0)
    assert np.all(np.isfinite(h["theta_hat"]))
    assert np.all(h["theta_hat"] >= 0.0)        # projection: the masses stay physical
    print(f"after 8 s at rest: ||P||2 = {h['P_norm'][-1]:.4g} (k0 = {ctrl.k0}), theta_hat "
          f"{h['theta_hat'][-1]}")


# ---------------------------------------------------------------------------
# an independent composite Slotine-Li adaptive controller
# ---------------------------------------------------------------------------

class Recorder:
    """Wraps a controller; records (t, y, ref index) and τ."""

    def __init__(self, inner):
        self.inner, self.name, self.log = inner, inner.name, []

    def reset(self, t0, y0, ref0):
        self.inner.reset(t0, y0, ref0)

    def step(self, t, y, ref):
        tau = self.inner.step(t, y, ref)
        self.log.append((t, y.copy(), ref.k, tau.copy()))
        return tau

    def diagnostics(self):
        return {}


def slotine_li_composite(mech, ref, log, *, lam, kr, ke, dt, armature, force_limit,
                         theta0, p0, k0, lambda0, lam_f, R, fc=200.0):
    """Composite adaptive control (Slotine & Li 1989) with a bounded-gain-forgetting
    gain, written from scratch: e = q − q_d; filtered differences for ė and
    (for dq_r/dt) for ė again; q̇_r = q̇_d − Λe, s = ė + Λe; τ = Yθ̂ − K_r s − K_e e;
    prediction from momentum at the hold-interval midpoint through λ_f/(s + λ_f)."""
    model = base.ControllerModel(mech, armature)
    ps = thesis_set(mech)
    E, pif = ps.E, ps.pi_fixed
    comp = model.res.compiled
    a = np.exp(-2 * np.pi * fc * dt)
    hb = 0.5 * lam_f * dt
    fa, fb = (1 - hb) / (1 + hb), hb / (1 + hb)
    theta, Q = np.array(theta0, float), np.eye(3) / p0
    pn = p0
    taus = []
    ev_e = None
    yp = tp = None
    z = prev = None
    model.reset(ref.q_full[0])
    for t, y, k, _ in log:
        qd, dqd = ref.q[k], ref.dq[k]
        e = y - qd
        if ev_e is None:
            ev_e, de, ev_y, v = e.copy(), np.zeros(3), y.copy(), np.zeros(3)
            ed_prev, dde = e.copy(), np.zeros(3)
        else:
            de = a * de + (1 - a) * (e - ev_e) / dt
            ev_e = e.copy()
            v = a * v + (1 - a) * (y - ev_y) / dt
            ev_y = y.copy()
            dde = a * dde + (1 - a) * (e - ed_prev) / dt       # ė* of e* = e (Γ = 0)
            ed_prev = e.copy()
        qr_dot = dqd - lam * e
        qr_ddot = ref.ddq_hold[k] - lam * dde
        s = de + lam * e
        Ypi = model.slotine_li(y, v, qr_dot, qr_ddot)
        Y = Ypi @ E
        fixed = Ypi @ pif + armature * qr_ddot
        # prediction
        Qn = np.exp(-lambda0 * max(0.0, 1 - pn / k0) * dt) * Q
        A, b = Qn.copy(), Qn @ theta
        if yp is not None:
            qm, vm = 0.5 * (y + yp), (y - yp) / dt
            full = model.closure(qm).copy()
            Yp, Yb = comp.Y_momentum(full, vm), comp.Y_momentum_bias(full, vm)
            P1 = np.column_stack([Yp @ E, Yp @ pif + armature * vm])
            B1 = np.column_stack([Yb @ E, Yb @ pif])
            if z is None:
                z = [P1.copy(), np.zeros_like(B1), np.zeros(3)]
            else:
                z = [fa * z[0] + fb * (P1 + prev[0]), fa * z[1] + fb * (B1 + prev[1]),
                     fa * z[2] + fb * (tp + prev[2])]
            prev = (P1, B1, tp)
            Wa = lam_f * (P1 - z[0]) + z[1]
            W, w0 = Wa[:, :3], Wa[:, 3]
            WRW = (W.T * R) @ W
            Qn = Qn + dt * WRW
            A = Qn + dt * WRW
            b = Qn @ theta + dt * (W.T * R) @ (z[2] - w0)
        b = b - dt * Y.T @ s
        Q = 0.5 * (Qn + Qn.T)
        theta = np.linalg.solve(A, b)
        pn = np.abs(np.linalg.inv(Q)).sum(axis=1).max()      # ‖P̄‖∞, the bound in (5.10)
        tau = Y @ theta + fixed - kr * s - ke * e
        taus.append(tau)
        tp, yp = np.clip(tau, -force_limit, force_limit), y.copy()
    return np.array(taus), theta


def test_as_with_gamma_zero_equals_independent_composite_slotine_li(prr):
    """`as` with Γ = 0 (and `adaptive`) on ch5-line, default plant and sensors:
    the same forces as the independent implementation above, sample by sample."""
    st = experiments.setup("ch5-line", mech=prr)
    sim = Simulator(prr, st.plant, SensorConfig(), dt=st.dt)
    logs = {}
    for name, opts in (("as", {"gamma": 0.0, "bandwidth": 247.1}), ("adaptive", {})):
        model = base.ControllerModel(prr, st.plant.armature, resources=sim.res)
        ctx = base.ControllerContext(prr, model, st.dt, st.plant.force_limit, st.experiment, st.reference)
        rec = Recorder(registry.make(name, ctx, **opts))
        sim.run(rec, st.reference, progress=False)
        logs[name] = rec
    c = logs["as"].inner
    g = c.gains()
    taus, theta = slotine_li_composite(
        prr, st.reference, logs["as"].log, lam=np.asarray(g["lambda_per_s"]),
        kr=np.asarray(g["kr_N_s_per_m"]), ke=np.asarray(g["ke_N_per_m"]), dt=st.dt,
        armature=st.plant.armature, force_limit=st.plant.force_limit, theta0=THETA0,
        p0=c.p0, k0=c.k0, lambda0=c.lambda0, lam_f=c.lam_f, R=c.R)
    ref_tau = np.array([l[3] for l in logs["as"].log])
    np.testing.assert_allclose(taus, ref_tau, rtol=1e-9, atol=1e-9 * np.abs(ref_tau).max())
    np.testing.assert_allclose(theta, c.theta_hat, rtol=1e-9)
    np.testing.assert_allclose(np.array([l[3] for l in logs["adaptive"].log]), ref_tau,
                               rtol=1e-12, atol=1e-12 * np.abs(ref_tau).max())
