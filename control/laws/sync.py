"""The synchronized law (3.10) (:class:`~prr_dyn.control.synchronized.Synchronized`):
its one definition, as a sample law; :func:`sync_errors` also serves the A-S law."""
from __future__ import annotations

import casadi as ca

from .common import LawSpec, estimator_update, friction_blocks, friction_feedforward, friction_params

__all__ = ["SynchronizedLaw", "sync_errors", "coupling_function"]

_COUPLING = {}


def coupling_function(n: int, m: int) -> ca.Function:
    """coupling(J_p, J_p^d, q̇_d, ζ) -> (E, ‖M‖∞): the second term of (3.5)/(5.1)
    with ė as its first term (docs/departures.md §1), M = I − J_p (J_p^d)⁻¹,
    ‖M‖∞ the max absolute row sum, E = M q̇_d / max(‖M‖∞, ζ); J_p (n × m)
    of the measured configuration, J_p^d of the desired pose (4.7)."""
    if (n, m) not in _COUPLING:
        Jp, Jpd = ca.SX.sym("Jp", n, m), ca.SX.sym("Jp_d", n, m)
        dq, zeta = ca.SX.sym("dq_d", n), ca.SX.sym("zeta")
        A = ca.solve(Jpd.T, Jp.T).T
        M = ca.DM.eye(n) - A
        norm = ca.mmax(ca.sum2(ca.fabs(M)))
        E = ca.mtimes(M, dq) / ca.fmax(norm, zeta)
        _COUPLING[(n, m)] = ca.Function("coupling", [Jp, Jpd, dq, zeta], [E, norm],
                                        ["Jp", "Jp_d", "dq_d", "zeta"], ["E", "M_norm"])
    return _COUPLING[(n, m)]


def sync_errors(ctrl, x, y, de_base, r, p, model) -> dict:
    """The errors of one sample, thesis sign (e = y − q^d), with the
    corrections of docs/departures.md §1-§3: ė̂ (the base estimator's, sign
    flipped), E and ε = ė + E (3.5)/(5.1), e* = e + Γ ε (3.6), ė*̂ (the
    second estimator on e*), ū = q̇^d − Λ e* (3.7), dū/dt = q̈^d − Λ ė*̂,
    r̄ = ė + Λ e*; the A-S law (5.1)-(5.4) uses the same."""
    e = y - r["q"]
    de = -de_base
    Jp = model.jacobian_p(y)
    n, m = r["Jp"].shape
    E, norm = coupling_function(n, m)(Jp, r["Jp"], r["dq"], p["zeta"])
    eps = de + E
    estar = e + p["gamma"] * eps
    destar = estimator_update(p["alpha2"], p["vgain2"], x["estar_prev"], x["destar"], estar)
    u = r["dq"] - p["lam"] * estar
    ddq_d = r["ddq_hold"] if ctrl.feedforward == "hold" else r["ddq"]
    du = ddq_d - p["lam"] * destar
    rr = de + p["lam"] * estar
    return {"e": e, "de": de, "E": E, "M_norm": norm, "eps": eps, "estar": estar,
            "destar": destar, "u": u, "du": du, "r": rr}


def feedback(err, p):
    """−K_r r̄ − K_e e* of (3.10)/(5.7) (K_r, K_e full n × n matrices: ∝ Ĥ₀
    or diagonal, :func:`~prr_dyn.control.synchronized.design_gains`)."""
    return -ca.mtimes(p["kr"], err["r"]) - ca.mtimes(p["ke"], err["estar"])


class SynchronizedLaw(LawSpec):
    """τ = Ĥ dū/dt + Ĉ ū + Ĝ − K_r r̄ − K_e e* (3.10)."""
    name = "sync"

    def key(self, ctrl):
        return (ctrl.feedforward, ctrl.friction is not None)

    def blocks(self, ctrl):
        n = ctrl.n
        return ([("estar_prev", n, "m | rad", "last coupling error e* (3.6)"),
                 ("destar", n, "m/s | rad/s", "estimate of d(e*)/dt")],
                [("lam", n, "1/s", "Lambda"), ("gamma", n, "s", "Gamma"),
                 ("kr", (n, n), "N s/m | N m s/rad", "K_r"), ("ke", (n, n), "N/m | N m/rad", "K_e"),
                 ("zeta", 1, "1", "zeta of (3.5)"),
                 ("alpha2", 1, "1", "de* estimator low-pass coefficient"),
                 ("vgain2", 1, "1/s", "(1 - alpha2)/dt")] + friction_blocks(ctrl),
                [("eps", n, "m/s | rad/s", "synchronization error (3.5)"),
                 ("estar", n, "m | rad", "coupling error (3.6)"),
                 ("M_norm", 1, "1", "||I - J_p (J_p^d)^-1||_inf")])

    def sample(self, ctrl, x, y, dy, e, de, r, p, model):
        err = sync_errors(ctrl, x, y, de, r, p, model)
        tau = friction_feedforward(ctrl, model.h_c_g(y, dy, err["u"], err["du"]) + feedback(err, p),
                                   dy, p)
        return tau, self.next_state(err), {k: err[k] for k in ("eps", "estar", "M_norm")}

    def initial(self, ctrl, y0, r, p, model):
        """e* estimator at e*(0) = e0 + Γ E(y0), ė* = 0 (ė̂(0) = 0: the estimators start at rest)."""
        n, m = r["Jp"].shape
        E, _ = coupling_function(n, m)(model.jacobian_p(y0), r["Jp"], r["dq"], p["zeta"])
        return {"estar_prev": (y0 - r["q"]) + p["gamma"] * E}

    @staticmethod
    def next_state(err):
        return {"estar_prev": err["estar"], "destar": err["destar"]}

    def params(self, ctrl):
        ev = ctrl.estar_velocity
        return {"lam": ctrl.lam, "gamma": ctrl.gamma, "kr": ctrl.kr, "ke": ctrl.ke,
                "zeta": ctrl.zeta, "alpha2": ev.alpha, "vgain2": ev._gain} | friction_params(ctrl)

    def load(self, ctrl, x, logs):
        ctrl.estar_velocity.y, ctrl.estar_velocity.v = x["estar_prev"], x["destar"]
