"""Adaptive synchronized (A-S) control (5.7)-(5.10) and its estimator."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from prr_dyn.control import base, registry
from prr_dyn.control.laws.adaptive import bgf_function
from prr_dyn.identification.parameters import THESIS_GROUPS, thesis_set
from prr_dyn.model.properties import sample_states
from prr_dyn.reference import trajectory
from prr_dyn.simulation.runner import simulate
from prr_dyn.simulation.simulator import PlantConfig, SensorConfig, Simulator
from prr_dyn.thesis import experiments, reproduce
from prr_dyn.thesis.experiments import THETA0

TRUE = np.array([4.045, 0.363, 3.512])      # the URDF's masses = the plant's (no payload)


def test_lyapunov_512_non_increasing_gamma_zero(prr, fine_loop):
    """Γ = 0 (`adaptive`), plant structure = model (no damping), exact
    measurements, 5 kHz, θ̂(0) = (3.90, 0.32, 3.3) kg, ch5-line's path and a
    joint offset: V (5.12) = ½[r̄ᵀHr̄ + θ̃ᵀP̄⁻¹θ̃ + e*ᵀK_e e*] never rises by more
    than 1e-4 V(0) per step and decays."""
    st = fine_loop.fine_setup(prr, "ch5-line", duration=0.2)
    res, ctrl, _ = fine_loop.run_from_offset(prr, st, "adaptive", **fine_loop.PLAIN)
    g = ctrl.gains()
    err = fine_loop.true_errors(prr, res, st.reference, g)
    h = ctrl.history
    th = h["theta_hat"] - TRUE
    ke = np.asarray(g["ke_N_per_m"])
    r, es = err["r"], err["estar"]
    V = 0.5 * (np.einsum("ki,kij,kj->k", r, err["H"], r) + np.einsum("ki,kij,kj->k", th, h["Q"], th)
               + np.einsum("ki,ij,kj->k", es, ke, es))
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


def test_errors_converge_on_exciting_trajectory(excitation_run, prr, fine_loop):
    """e, ε, e* → 0: their max over the last second ≤ 20 % of that over the
    first (what is left is the 1 kHz discretization floor, ~0.2 µm)."""
    run = excitation_run
    g = run.controller.gains()
    err = fine_loop.true_errors(prr, run.result, run.setup.reference, g)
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
    a 5 s estimator-only dwell of 10⁵ steps: P̄ stays positive definite,
    ‖P̄‖₂ < k₀ (and ≤ ‖P̄‖∞), the forgetting stops as ‖P̄‖∞ (the bound
    (5.10) is evaluated with) → k₀, and the joints hold the set point to the
    encoder's resolution."""
    g, k0, p0 = len(THETA0), 100.0, 10.0
    dwell = bgf_function(3, g).mapaccum("dwell", 100_000, 3)       # the law's update, no data
    zeros = np.zeros((3, g))
    out = dwell(theta=np.asarray(THETA0, float), Q=np.eye(g) / p0, lam=10.0 * (1 - p0 / k0),
                Y=zeros, r=np.zeros(3), W=zeros, rhs=np.zeros(3), R=np.ones(3), dt=1e-3,
                lambda0=10.0, k0=k0, lower=np.full(g, -np.inf), upper=np.full(g, np.inf),
                floor=np.full(g, -np.inf), scale=np.ones(g))
    Q = np.array(out["Q_next"])[:, -g:]
    p_norm = 1.0 / np.linalg.eigvalsh(Q)[0]
    assert np.linalg.eigvalsh(np.linalg.inv(Q))[0] > 0 and 0.999 * k0 < p_norm < k0
    np.testing.assert_allclose(np.array(out["theta_next"])[:, -1], THETA0)
    mech = prr
    st = experiments.setup("ch5-line", mech=mech)
    ref = trajectory.constant_reference(mech, st.reference.q[-1], 8001)
    sim = Simulator(mech, st.plant, SensorConfig(), dt=1e-3)
    model = base.ControllerModel(mech, st.plant.armature, resources=sim.res)
    # the preset's θ (the thesis's set from θ̂(0) = THETA0) and tuned ω
    ctx = base.ControllerContext(mech, model, 1e-3, st.plant.force_limit, st.experiment, ref)
    ctrl = registry.make("as", ctx)
    assert ctrl.gain_source == "tuned" and ctrl.pset.names == tuple(THESIS_GROUPS)
    res = sim.run(ctrl, ref, progress=False)
    h = ctrl.history
    assert np.all(h["P_min_eig"] > 0)
    assert np.all(h["P_norm"] <= h["P_bound"] * (1 + 1e-12))  # ‖P̄‖₂ ≤ ‖P̄‖∞ (round-off of eigvalsh)
    assert np.all(h["P_norm"] < ctrl.k0)     # the guarantee; ‖P̄‖∞ itself may pass k₀ slightly
    assert h["P_bound"][-1] > 0.99 * ctrl.k0 and h["forgetting"][-1] < 0.01 * ctrl.lambda0
    # Without excitation the encoder noise drives θ̂ to the projection bound
    # (module docstring of prr_dyn.control.adaptive); the loop must not pay
    # for it: the joints stay within two encoder counts (3 µm) of the set
    # point for the whole 8 s (measured 2.3 µm; 2.6 µm with θ̂ frozen).
    err = np.abs(res.q - ref.q).max()
    count = SensorConfig().resolution
    print(f"after 8 s at rest: ||P||2 = {h['P_norm'][-1]:.4g} (k0 = {ctrl.k0}), theta_hat "
          f"{h['theta_hat'][-1]}, max |e| = {err * 1e6:.3g} um")
    assert err <= 2 * count, err


# ---------------------------------------------------------------------------
# the law (5.7) against H, C, G of Pinocchio (no regressor)
# ---------------------------------------------------------------------------

def thesis_masses(theta) -> dict:
    """link → kg of the thesis set's θ = (m_platform, m_link, m_bracket)."""
    return {link: float(theta[k]) for k, name in enumerate(THESIS_GROUPS)
            for link in THESIS_GROUPS[name]}


def test_slotine_li_regressor_times_theta_is_H_C_G_of_those_masses(prr, with_masses):
    """Y(q, q̇, u, u̇)(Eθ + π_fixed) = H u̇ + C(q, q̇) u + G with H, C, G from
    ``State`` (Pinocchio crba, Coriolis matrix, gravity) of the P-R-R whose
    URDF holds the masses θ: the compiled Slotine-Li regressor and the thesis
    set's E checked together against a path that uses neither. Three θ far
    from nominal (×0.5 … ×1.5), ten states each. Relative to ‖H u̇‖ + ‖C u‖
    + ‖G‖ (no cancellation in the scale): two float64 evaluations of the same
    dynamics at configurations closed by two Newton solves, each to 1e-14 m
    (measured ≤ 1.3e-12 relative to ‖τ‖); bound 1e-11."""
    model = base.ControllerModel(prr, np.zeros(prr.n))
    pset = thesis_set(prr)
    states, _ = sample_states(prr, 10, seed=5)
    rng = np.random.default_rng(6)
    worst = 0.0
    for theta in pset.nominal * rng.uniform(0.5, 1.5, (3, pset.size)):
        mech = with_masses("prr", thesis_masses(theta))
        for s in states:
            u, du = rng.normal(size=prr.n) * 0.1, rng.normal(size=prr.n) * 5.0
            got = model.slotine_li(s.q_a, s.v_a, u, du) @ pset.pi(theta)
            ref = mech.state(s.q_a, s.v_a, q_guess=s.q)
            want = ref.H @ du + ref.C @ u + ref.G
            scale = np.linalg.norm(ref.H @ du) + np.linalg.norm(ref.C @ u) + np.linalg.norm(ref.G)
            worst = max(worst, np.linalg.norm(got - want) / scale)
    print(f"max relative difference {worst:.3g}")
    assert worst <= 1e-11, worst


def logged_samples(ctrl, res):
    """Per sample of a run: the reading y, the velocity estimate v̂, the
    law's ū, dū/dt, r̄, e*, θ̂_k, τ_k and the prediction data (W, τ_f − w₀)
    the estimator was given (None at sample 0: no hold interval yet), from
    the law's logs."""
    lg = ctrl.run_logs
    return [dict(y=res.y[k], v=lg["v"][k], theta=lg["theta"][k], tau=res.tau_cmd[k],
                 u=lg["u"][k], du=lg["du"][k], r=lg["r"][k], estar=lg["estar"][k],
                 pred=None if k == 0 else (lg["W"][k], lg["pred_rhs"][k]))
            for k in range(len(res.t))]


@pytest.fixture(scope="module", params=["as", "adaptive"])
def recorded_run(request, prr):
    """``as`` (Γ of the gain rule) or ``adaptive`` (Γ = 0) on ch5-line, plant
    = the controllers' model structure (no damping), exact sensors."""
    st = experiments.setup("ch5-line", mech=prr)
    plant = PlantConfig.default(prr, damping=0.0)
    sim = Simulator(prr, plant, SensorConfig.exact(), dt=st.dt)
    model = base.ControllerModel(prr, plant.armature, resources=sim.res)
    ctx = base.ControllerContext(prr, model, st.dt, plant.force_limit, st.experiment, st.reference)
    ctrl = registry.make(request.param, ctx)
    res = sim.run(ctrl, st.reference, progress=False)
    return SimpleNamespace(inner=ctrl, log=logged_samples(ctrl, res)), plant


def test_force_is_the_law_57_from_H_C_G_of_the_estimate(recorded_run, with_masses):
    """τ_k = (Ĥ + diag(armature)) dū/dt + Ĉ(y, v̂) ū + Ĝ − K_r r̄ − K_e e* (5.7)
    (K_r, K_e matrices ∝ Ĥ₀, or diagonal, as the controller reports them)
    with Ĥ, Ĉ, Ĝ from ``State`` of the P-R-R whose URDF holds the masses
    θ̂_k the controller had at that sample (Pinocchio; no regressor, no E),
    every 5th sample of the run. 1e-12 relative to max |τ|: round-off of two
    evaluations of the same dynamics (measured 1.8e-16)."""
    rec, plant = recorded_run
    g = rec.inner.gains()
    kr, ke = (np.atleast_2d(np.asarray(g[k])) for k in ("kr_N_s_per_m", "ke_N_per_m"))
    kr, ke = (np.diag(m[0]) if m.shape[0] == 1 else m for m in (kr, ke))
    taus = np.array([entry["tau"] for entry in rec.log])
    assert np.ptp(np.array([entry["theta"] for entry in rec.log]), axis=0).min() > 1e-3  # θ̂ moved (kg)
    worst = 0.0
    for entry in rec.log[::5]:
        s = with_masses("prr", thesis_masses(entry["theta"])).state(entry["y"], entry["v"])
        law = (s.H + np.diag(plant.armature)) @ entry["du"] + s.C @ entry["u"] + s.G \
            - kr @ entry["r"] - ke @ entry["estar"]
        worst = max(worst, np.abs(entry["tau"] - law).max())
    print(f"max |τ − law| = {worst:.3g} N of max |τ| = {np.abs(taus).max():.4g} N")
    assert worst <= 1e-12 * np.abs(taus).max(), worst


#: Bound of the filtered prediction error with the true θ (relative to max
#: ‖τ_f − w₀‖). The sampled identity Wθ + w₀ = τ_f holds to the error of the
#: midpoint difference v_m (second order in Δt) and of the Tustin filter on
#: the momentum regressor (O(Δt²) for smooth signals): measured 6.4e-5
#: relative on ch5-line at 1 kHz (0.0035 N of 54 N); 5e-4 leaves a factor 8.
#: Forgetting the armature's column or the hold interval's force gives O(1).
PREDICTION_RTOL = 5e-4


def test_prediction_regressor_matches_the_plant(recorded_run):
    """With the plant's own masses θ (= the URDF's) the filtered prediction
    error Wθ − (τ_f − w₀) the estimator was fed nearly vanishes along the run:
    W (momentum regressors, E, π_fixed, armature) and τ_f (the held, clipped
    force) describe the simulated plant, which integrates its own dynamics."""
    rec, _ = recorded_run
    theta = thesis_set(rec.inner.context.mech).nominal
    pred = [entry["pred"] for entry in rec.log if entry["pred"] is not None]
    assert len(pred) == len(rec.log) - 1                  # every sample but the first
    scale = max(np.abs(rhs).max() for _, rhs in pred)
    worst = max(np.abs(W @ theta - rhs).max() for W, rhs in pred)
    print(f"max |Wθ − (τ_f − w0)| = {worst:.3g} N of max |τ_f − w0| = {scale:.4g} N")
    assert worst <= PREDICTION_RTOL * scale, (worst, scale)


def _bgf_step(theta, Q, lam, Y, r, W, rhs, R, *, dt, lambda0, k0):
    """One update of the law's estimator (scale 1, no box, no floor)."""
    g = len(theta)
    out = bgf_function(len(r), g)(theta=theta, Q=Q, lam=lam, Y=Y, r=r, W=W, rhs=rhs, R=R, dt=dt,
                                  lambda0=lambda0, k0=k0, lower=np.full(g, -np.inf),
                                  upper=np.full(g, np.inf), floor=np.full(g, -np.inf),
                                  scale=np.ones(g))
    return (np.array(out["theta_next"]).ravel(), np.array(out["Q_next"]),
            float(out["lam_next"]), float(out["P_bound"]))


def test_bgf_estimator_step_is_its_documented_discretization():
    """One update of the law's estimator (:func:`bgf_function`) against the
    equations of the module docstring of prr_dyn.control.adaptive (steps
    2-3), solved here directly. This is a specification check of the
    discretization, not an independent physics check (that is what the
    Lyapunov, convergence and law tests do): it fixes the forgetting factor
    e^{−λ_{k−1}Δt}, the implicit prediction term and the explicit tracking
    term. A consistent prediction (τ_f − w₀ = Wθ*) then makes θ* a fixed
    point: the estimate converges to it."""
    rng = np.random.default_rng(3)
    dt, lam0, k0, p0 = 1e-3, 10.0, 100.0, 10.0
    W, Y = rng.normal(size=(3, 3)) * 20, rng.normal(size=(3, 3)) * 20
    r, rhs, R = rng.normal(size=3) * 1e-3, rng.normal(size=3) * 50, np.full(3, 1e3 / 5e3)
    theta0, Q0 = np.asarray(THETA0, float), np.eye(3) / p0
    lam = lam0 * (1 - p0 / k0)
    WRW = W.T @ np.diag(R) @ W
    Q1 = np.exp(-lam * dt) * Q0 + dt * WRW
    theta1 = np.linalg.solve(Q1 + dt * WRW, Q1 @ theta0 - dt * Y.T @ r + dt * W.T @ (R * rhs))
    kw = dict(dt=dt, lambda0=lam0, k0=k0)
    th, Q, lam_n, p_bound = _bgf_step(theta0, Q0, lam, Y, r, W, rhs, R, **kw)
    np.testing.assert_allclose(Q, Q1, rtol=1e-14)
    np.testing.assert_allclose(th, theta1, rtol=1e-12)   # two 3×3 solves: κ·eps
    p = np.abs(np.linalg.inv(Q1)).sum(axis=1).max()      # ‖P̄‖∞, the bound (5.10) uses
    assert p_bound == pytest.approx(p, rel=1e-13)
    assert lam_n == pytest.approx(lam0 * max(0.0, 1 - p / k0), rel=1e-13)
    target = np.array([4.5, 0.4, 3.0])
    err0 = np.linalg.norm(th - target)
    zY, zr = np.zeros((3, 3)), np.zeros(3)
    for _ in range(2000):
        th, Q, lam_n, _ = _bgf_step(th, Q, lam_n, zY, zr, W, W @ target, R, **kw)
    assert np.linalg.norm(th - target) <= 1e-6 * err0      # measured 2.8e-8
    th, *_ = _bgf_step(target.copy(), Q, lam_n, zY, zr, W, W @ target, R, **kw)
    # a fixed point, to the round-off of the law's closed-form 3×3 solve:
    # backward error ~ κ(A)·ε, A = Q + Δt WᵀRW (κ measured 2.2e3: bound 4.9e-12; error 3e-13)
    A = Q + dt * W.T @ np.diag(R) @ W
    np.testing.assert_allclose(th, target, rtol=10 * np.linalg.cond(A) * np.finfo(float).eps)


def test_compiled_update_keeps_a_diverged_estimate_non_finite():
    """A non-finite update (here an infinite prediction datum, as an
    overflowing P̄ gives) must not be hidden behind the box or the mass
    floor (C's fmax maps NaN to the bound: 0 kg), so that both loops raise
    "diverged" at the first non-finite force
    (:meth:`AdaptiveSynchronized.non_finite_message`)."""
    dt, lam0, k0, p0 = 1e-3, 10.0, 100.0, 10.0
    W, R = np.eye(3), np.ones(3)
    rhs = np.array([np.inf, 1.0, 1.0])
    g = len(THETA0)
    Q0, lam = np.eye(g) / p0, lam0 * (1 - p0 / k0)
    out = bgf_function(3, g)(theta=np.asarray(THETA0, float), Q=Q0, lam=lam, Y=np.zeros((3, g)),
                             r=np.zeros(3), W=W, rhs=rhs, R=R, dt=dt, lambda0=lam0, k0=k0,
                             lower=np.zeros(g), upper=np.full(g, 50.0), floor=np.zeros(g),
                             scale=np.ones(g))
    theta = np.asarray(out["theta_next"]).ravel()
    assert not np.all(np.isfinite(theta)), theta
    ok = np.asarray(THETA0, float)
    out = bgf_function(3, g)(theta=ok, Q=Q0, lam=lam, Y=np.zeros((3, g)), r=np.zeros(3), W=W,
                             rhs=W @ ok, R=R, dt=dt, lambda0=lam0, k0=k0, lower=np.zeros(g),
                             upper=np.full(g, 50.0), floor=np.zeros(g), scale=np.ones(g))
    np.testing.assert_allclose(np.asarray(out["theta_next"]).ravel(), ok, rtol=1e-13)  # fixed point
