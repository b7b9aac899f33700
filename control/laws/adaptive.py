"""The A-S and adaptive laws (5.7)-(5.10) with the bounded-gain-forgetting
composite estimator (:mod:`prr_dyn.control.adaptive`) as a compiled sample law.

The parameter set's E and π_fixed, and its friction map F with the
basis's v_s and ε (:mod:`prr_dyn.identification.friction`), are embedded as
constants (their sparsity is used); everything else — gains, forgetting, filter, weight, projection
box — is a parameter. The first two samples follow the reference's start:
sample 0 has no prediction data (W = 0, τ_f − w₀ = 0, the closure warm start
untouched), sample 1 starts the filter (W = 0 exactly); ``count`` counts
them (0, 1, then 2).
"""
from __future__ import annotations

import hashlib

import casadi as ca
import numpy as np

from prr_dyn.identification.regressor import tustin_cascade
from prr_dyn.model.drive_lag import lag_step

from .common import LawSpec, friction_feedforward
from .projection import full_body_projection
from .sync import SynchronizedLaw, feedback, sync_errors

__all__ = ["AdaptiveLaw", "bgf_function", "projection_floor"]

_BGF = {}

#: Largest parameter set of a compiled A-S law. Set when the update's g × g
#: solve and inverse were symbolic at every size (they grow as g³ in
#: generated code; now only up to :data:`SYMBOLIC_SOLVE`): measured on the
#: loaded 2-core machine, the five-bar's full set (40) made its closed-loop
#: test 85 s compiled (the compilation) against 4.6 s on the Python loop;
#: the 21 masses of the Gough-Stewart compile. Larger sets run uncompiled
#: (:meth:`AdaptiveLaw.uncompiled`), the same law evaluated by CasADi.
MAX_PARAMETERS = 32


#: Largest parameter set whose estimator update solves and inverts its
#: g × g information matrix symbolically (closed-form expressions, the
#: cheapest for small g: 0.13 µs for the P-R-R's 3 masses); larger sets
#: factorize it numerically in the generated code (CasADi's ``ldl`` linear
#: solver: A and Q are symmetric positive definite). Measured for g = 21
#: (n = 6; the function alone, generated, compiled by gcc and timed): symbolic 1.9 MB
#: of C and 89 µs at -O0; LDL 32 kB, 63 µs at -O0, 19 µs at -O1.
SYMBOLIC_SOLVE = 6


def bgf_function(n: int, g: int) -> ca.Function:
    """One update of :class:`~prr_dyn.control.adaptive.BGFEstimator` (its
    module docstring, steps 2-3, with ‖P̄‖∞ in (5.10)):
    (θ̂, Q, λ, Y, r̄, W, τ_f − w₀, R, Δt, λ₀, k₀, lower, upper, floor, s) -> (θ̂⁺, Q⁺, λ⁺, ‖P̄⁺‖∞),
    run on the scaled parameters θ/s (Y, W times diag(s); Q that of θ/s):
    the box [lower, upper], then the consistency projection where it is a clip
    (θ̂ ≥ floor: 0 kg on mass parameters, −∞ elsewhere; :func:`projection_floor`).
    The solve and the inverse are symbolic up to :data:`SYMBOLIC_SOLVE`
    parameters, numerical above."""
    if (n, g) not in _BGF:
        S = ca.SX if g <= SYMBOLIC_SOLVE else ca.MX
        th, Q, lam = S.sym("theta", g), S.sym("Q", g, g), S.sym("lam")
        Y, r, W = S.sym("Y", n, g), S.sym("r", n), S.sym("W", n, g)
        rhs, R, dt = S.sym("rhs", n), S.sym("R", n), S.sym("dt")
        lam0, k0, lo, hi = S.sym("lambda0"), S.sym("k0"), S.sym("lo", g), S.sym("hi", g)
        floor, sc = S.sym("floor", g), S.sym("scale", g)
        ths = th / sc                              # scaled parameters θ/s
        Ysc, Wsc = Y * ca.repmat(sc.T, n, 1), W * ca.repmat(sc.T, n, 1)
        Qp = ca.exp(-lam * dt) * Q
        WR = Wsc.T * ca.repmat(R.T, g, 1)
        WRW = ca.mtimes(WR, Wsc)
        Qp = Qp + dt * WRW
        A = Qp + dt * WRW
        b = ca.mtimes(Qp, ths) + dt * ca.mtimes(WR, rhs)
        b = b - dt * ca.mtimes(Ysc.T, r)
        Qn = 0.5 * (Qp + Qp.T)
        if S is ca.SX:
            raw, P = ca.solve(A, b) * sc, ca.inv(Qn)
        else:
            raw, P = ca.solve(A, b, "ldl") * sc, ca.solve(Qn, ca.MX.eye(g), "ldl")
        clipped = ca.fmax(ca.fmin(ca.fmax(raw, lo), hi), floor)
        # fmax/fmin map NaN to the bound: keep a non-finite θ̂ non-finite, so that the
        # loop reports the divergence the reference raises (raise_first_failure)
        thn = ca.vertcat(*[ca.if_else(ca.fabs(raw[i]) < ca.inf, clipped[i], raw[i]) for i in range(g)])
        active = ca.sum1(ca.vertcat(*[ca.if_else(thn[i] != raw[i], 1.0, 0.0) for i in range(g)]))
        P = 0.5 * (P + P.T)
        pb = ca.mmax(ca.sum2(ca.fabs(P)))
        lamn = lam0 * ca.fmax(0.0, 1.0 - pb / k0)
        outs = (thn, Qn, lamn, pb, active)
        _BGF[(n, g)] = ca.Function("bgf", [th, Q, lam, Y, r, W, rhs, R, dt, lam0, k0, lo, hi, floor, sc],
                                   [ca.cse(x) for x in outs] if S is ca.SX else list(outs),
                                   ["theta", "Q", "lam", "Y", "r", "W", "rhs", "R", "dt",
                                    "lambda0", "k0", "lower", "upper", "floor", "scale"],
                                   ["theta_next", "Q_next", "lam_next", "P_bound", "active"])
    return _BGF[(n, g)]


def projection_floor(projection, g: int):
    """The floor θ̂ ≥ f (g,) of ``projection``'s fixed-operation form (the
    clip, then the full bodies' :func:`~.projection.full_body_projection`;
    :meth:`~prr_dyn.identification.consistency.ConsistencyProjection.fixed_floor`),
    or None if the reference may bisect. No projection: −∞."""
    if projection is None:
        return np.full(g, -np.inf)
    return projection.fixed_floor()


class AdaptiveLaw(LawSpec):
    """τ = Y θ̂ + τ_fixed − K_r r̄ − K_e e* (5.7), θ̂ from (5.8)-(5.10); one law
    for ``as`` and ``adaptive`` (Γ = 0 is a parameter value)."""
    name = "as"
    header_note = ("The parameter set's E and pi_fixed (pi = E theta + pi_fixed) and its friction "
                   "map F with v_s and eps (friction = F theta) are constants of the code.")

    def unsupported(self, ctrl):
        """Why the law cannot follow ``ctrl``, or None: its consistency
        projection is not of the fixed-operation form (a clip at 0 of masses
        and friction coefficients, then the projection of full bodies'
        pseudo-inertias); a parameter set holding part of a body's inertia
        would need a bisection back into the consistent set."""
        if projection_floor(ctrl.estimator.projection, ctrl.pset.size) is None:
            return (f"the consistency projection of {list(ctrl.pset.names)} is not a clip at 0 "
                    "with full-body projections (it may need to bisect); estimate masses, friction "
                    "coefficients or all 10 parameters of a body, or give theta_bounds (a box) "
                    "or theta_bounds=None")
        return None

    def uncompiled(self, ctrl):
        """More than :data:`MAX_PARAMETERS` parameters: the compiled loop is
        not built (its C takes too long to compile); the law runs uncompiled."""
        if ctrl.pset.size > MAX_PARAMETERS:
            return (f"{ctrl.pset.size} parameters: the compiled estimator update (a "
                    f"{ctrl.pset.size} x {ctrl.pset.size} solve and inverse) is compiled for at most "
                    f"{MAX_PARAMETERS}")
        return None

    def key(self, ctrl):
        fm = ctrl._fmap
        extra = b"" if fm is None else b"".join(np.ascontiguousarray(a).tobytes() for a in
                                                (fm.F, fm.stribeck_velocity, fm.smoothing))
        h = hashlib.sha256(np.ascontiguousarray(ctrl._E).tobytes()
                           + np.ascontiguousarray(ctrl._pi_fixed).tobytes() + extra).hexdigest()[:16]
        return (ctrl.feedforward, ctrl.adapt, ctrl.pset.size, h, ctrl.friction is not None,
                ctrl.filter.order, ctrl.adaptation)

    def blocks(self, ctrl):
        n, g, m = ctrl.n, ctrl.pset.size, ctrl.filter.order
        sb, pb, lb = SynchronizedLaw().blocks(ctrl)
        gp = g + 1
        sb = sb + [("count", 1, "1", "samples since reset, saturated at 2"),
                   ("y_last", n, "m | rad", "reading of the last sample (prediction data)"),
                   ("tau_last", n, "N | N m", "clipped force of the last sample"),
                   ("tau_last2", n, "N | N m", "clipped force of the sample before (0 before the start)"),
                   ("lag_out", n, "N | N m", "output of the drive lag the prediction assumes, at the sample"),
                   *[(f"zp{j}", (n, gp), "regressor", f"filter stage {j}: F_{j}[Y_p] of [Y_p E, Y_p pi_fixed + arm v]")
                     for j in range(1, m + 1)],
                   *[(f"zb{j}", (n, gp), "regressor", f"filter stage {j}: F_{j}[Y_b] of [Y_b E, Y_b pi_fixed]")
                     for j in range(1, m + 1)],
                   *[(f"zt{j}", n, "N | N m", f"filter stage {j}: F_{j}[tau] of the applied force")
                     for j in range(1, m + 1)],
                   ("Ap_last", (n, gp), "regressor", "filter input Y_p of the last update"),
                   ("Ab_last", (n, gp), "regressor", "filter input Y_b of the last update"),
                   ("tau_in_last", n, "N | N m", "filter input tau of the last update"),
                   ("theta", g, "set units (kg)", "parameter estimate"),
                   ("Q", (g, g), "inverse gain", "information matrix P^-1"),
                   ("lam_f", 1, "1/s", "forgetting factor lambda(t) of (5.10)"),
                   ("p_bound", 1, "gain", "||P||_inf of the last update")]
        pb = pb + [("R", n, "s/kg", "prediction weight R (diagonal)"),
                   ("lambda0", 1, "1/s", "forgetting rate lambda_0"),
                   ("k0", 1, "gain", "bound k_0 of ||P||"),
                   ("theta0", g, "set units (kg)", "initial estimate (init only)"),
                   ("p0", 1, "gain", "P(0) = p0 I (init only)"),
                   ("lower", g, "set units", "projection box, lower"),
                   ("upper", g, "set units", "projection box, upper"),
                   ("floor", g, "set units", "consistency projection: theta >= floor (0 on masses)"),
                   ("scale", g, "set units", "parameter scale s: the estimator runs on theta/s"),
                   ("fa", 1, "1", "filter coefficient (1 - h)/(1 + h), h = lambda_f dt/2"),
                   ("fb", 1, "1", "filter coefficient h/(1 + h)"),
                   ("flam", 1, "1/s", "filter bandwidth lambda_f"),
                   ("delay", 1, "sample", "computation delay the prediction assumes (0 or 1)"),
                   ("lag_a", 1, "1", "drive lag the prediction assumes: a = exp(-dt/T_a)"),
                   ("lag_b", 1, "1", "drive lag the prediction assumes: beta = (T_a/dt)(1 - a)")]
        lb = lb + [("theta", g, "set units", "estimate after the update"),
                   ("P_bound", 1, "gain", "||P||_inf used in (5.10)"),
                   ("lam_f", 1, "1/s", "forgetting factor after the update"),
                   ("active", 1, "1", "entries of theta the box or the projection changed"),
                   ("Q", (g, g), "inverse gain", "information matrix after the update"),
                   ("u", n, "m/s | rad/s", "command vector u (3.7)"),
                   ("du", n, "m/s^2 | rad/s^2", "du/dt"),
                   ("r", n, "m/s | rad/s", "r = de + Lambda e*"),
                   ("W", (n, g), "regressor", "filtered prediction regressor W (0 at sample 0)"),
                   ("pred_rhs", n, "N | N m", "tau_f - w0 of the prediction (0 at sample 0)"),
                   ("tau_in", n, "N | N m", "force the prediction assumes the drive applied over the "
                    "last hold interval (0 at sample 0)")]
        return sb, pb, lb

    def sample(self, ctrl, x, y, dy, e, de, r, p, model):
        n, g = ctrl.n, ctrl.pset.size
        arm = p["armature"]
        err = sync_errors(ctrl, x, y, de, r, p, model)
        c = x["count"]
        # tracking regressor at y, then the prediction data (the reference's order)
        Y, Yf = model.slotine_li_set(y, dy, err["u"], err["du"], ctrl._E, ctrl._pi_fixed)
        if ctrl._fmap is not None:             # friction columns at the velocity estimate
            Y = Y + ctrl._fmap.regressor(dy)
        fixed = friction_feedforward(ctrl, Yf + arm * err["du"], dy, p)
        Ya = Y
        if ctrl.adaptation == "desired":      # Y_d: measured q, reference velocity and acceleration
            ddq_d = r["ddq_hold"] if ctrl.feedforward == "hold" else r["ddq"]
            Ya, _ = model.slotine_li_set(y, r["dq"], r["dq"], ddq_d, ctrl._E, ctrl._pi_fixed)
            if ctrl._fmap is not None:
                Ya = Ya + ctrl._fmap.regressor(r["dq"])
        # step 1: prediction data of the last hold interval (none at sample 0)
        qm = 0.5 * (y + x["y_last"])
        vm = (y - x["y_last"]) / p["dt"]
        g0 = model.guess
        q = model.closure(qm)
        model.guess = ca.if_else(c > 0, model.guess, g0)
        YpE, Ypf, YbE, Ybf = model.momentum_set(q, vm, ctrl._E, ctrl._pi_fixed)
        if ctrl._fmap is not None:             # friction: algebraic in v, filtered as the bias
            YbE = YbE + ctrl._fmap.regressor(vm)
        Ap = ca.horzcat(YpE, Ypf + arm * vm)
        Ab = ca.horzcat(YbE, friction_feedforward(ctrl, Ybf, vm, p))    # fed-forward friction: in w₀
        a, b = p["fa"], p["fb"]
        tau_in, lag_next = lag_step(ca.if_else(p["delay"] > 0.5, x["tau_last2"], x["tau_last"]),
                                    x["lag_out"], p["lag_a"], p["lag_b"])
        on, started = c > 0, c > 1

        def pick(update, start, keep):
            return ca.if_else(started, update, ca.if_else(on, start, keep))
        m = ctrl.filter.order
        zp, zb, zt = ([x[f"{k}{j}"] for j in range(1, m + 1)] for k in ("zp", "zb", "zt"))
        zp = [pick(u, Ap, o) for u, o in zip(tustin_cascade(zp, Ap, x["Ap_last"], a, b), zp, strict=True)]
        zb = [pick(u, ca.MX.zeros(n, g + 1), o)
              for u, o in zip(tustin_cascade(zb, Ab, x["Ab_last"], a, b), zb, strict=True)]
        zt = [pick(u, ca.MX.zeros(n), o)
              for u, o in zip(tustin_cascade(zt, tau_in, x["tau_in_last"], a, b), zt, strict=True)]
        lower = Ap if m == 1 else zp[m - 2]          # F_{m-1}[Y_p]
        Wa = p["flam"] * (lower - zp[m - 1]) + zb[m - 1]
        tf = zt[m - 1]
        W = ca.if_else(on, Wa[:, :g], ca.MX.zeros(n, g))
        rhs = ca.if_else(on, tf - Wa[:, g], ca.MX.zeros(n))
        # estimator, law (5.7)
        theta, Q, lam_f, pbound = x["theta"], x["Q"], x["lam_f"], x["p_bound"]
        active = ca.MX(0)
        if ctrl.adapt:
            theta, Q, lam_f, pbound, active = bgf_function(n, g)(
                theta, Q, lam_f, Ya, err["r"], W, rhs, p["R"], p["dt"], p["lambda0"], p["k0"],
                p["lower"], p["upper"], p["floor"], p["scale"])
            theta = full_body_projection(ctrl.estimator.projection, theta)
        tau = ca.mtimes(Y, theta) + fixed + feedback(err, p)
        lim = p["force_limit"]
        nxt = SynchronizedLaw.next_state(err) | {
            "count": ca.fmin(c + 1, 2), "y_last": y, "tau_last": ca.fmin(ca.fmax(tau, -lim), lim),
            "tau_last2": x["tau_last"], "lag_out": ca.if_else(on, lag_next, x["lag_out"]),
            **{f"zp{j + 1}": v for j, v in enumerate(zp)}, **{f"zb{j + 1}": v for j, v in enumerate(zb)},
            **{f"zt{j + 1}": v for j, v in enumerate(zt)},
            "Ap_last": ca.if_else(on, Ap, x["Ap_last"]), "Ab_last": ca.if_else(on, Ab, x["Ab_last"]),
            "tau_in_last": ca.if_else(on, tau_in, x["tau_in_last"]),
            "theta": theta, "Q": Q, "lam_f": lam_f, "p_bound": pbound}
        log = {k: err[k] for k in ("eps", "estar", "M_norm")} | {
            "theta": theta, "P_bound": pbound, "lam_f": lam_f, "active": active, "Q": Q,
            "u": err["u"], "du": err["du"], "r": err["r"], "W": W, "pred_rhs": rhs,
            "tau_in": ca.if_else(on, tau_in, ca.MX.zeros(n))}
        return tau, nxt, log

    def initial(self, ctrl, y0, r, p, model):
        """As the synchronized law, plus θ̂(0), P̄(0) = p0 I and the first samples' markers."""
        g = ctrl.pset.size
        out = SynchronizedLaw().initial(ctrl, y0, r, p, model)
        out.update(y_last=y0, theta=p["theta0"], Q=ca.MX.eye(g) / p["p0"],
                   p_bound=p["p0"],
                   lam_f=p["lambda0"] * ca.fmax(0.0, 1.0 - p["p0"] / p["k0"]))
        return out

    def params(self, ctrl):
        est, flt = ctrl.estimator, ctrl.filter
        g = ctrl.pset.size
        lo, hi = (np.full(g, -np.inf), np.full(g, np.inf)) if est.bounds is None else est.bounds
        return SynchronizedLaw().params(ctrl) | {
            "R": ctrl.R, "lambda0": est.lambda0, "k0": est.k0, "lower": lo, "upper": hi,
            "floor": projection_floor(est.projection, g),
            "theta0": est.theta0, "p0": est.p0, "scale": est.scale,
            "fa": flt._a, "fb": flt._b, "flam": flt.lam, "delay": float(ctrl.delay),
            "lag_a": ctrl._lag_ab[0], "lag_b": ctrl._lag_ab[1]}

    def load(self, ctrl, x, logs):
        SynchronizedLaw().load(ctrl, x, logs)
        est = ctrl.estimator
        g = ctrl.pset.size
        # a 1 × 1 block unpacks as a vector (layouts keep (k, 1) blocks flat)
        est.theta, est.Q = x["theta"], np.reshape(x["Q"], (g, g))
        est.lam, est.p_bound = float(x["lam_f"][0]), float(x["p_bound"][0])
        est.P = np.linalg.inv(est.Q)
        est.P = 0.5 * (est.P + est.P.T)
        if logs:
            N, g = logs["theta"].shape
            # one (N, row) block: the history's rows stacked (not N row objects)
            ctrl._hist = [np.column_stack([logs["t"], logs["theta"], logs["P_bound"],
                                           logs["lam_f"], logs["active"], logs["Q"].reshape(N, g * g)])]
