"""What every sample law shares: the :class:`Law` object, the velocity
estimators and the controller's model queries on CasADi symbols.

A law is one ``casadi.Function``

    law(x, y, r, p) -> (tau, x_next, log)

of the controller state ``x``, the encoder reading ``y`` (n,) (m | rad),
the reference sample ``r`` and the parameters ``p`` (gains, filter
coefficients, the model's armature, ...), each a flat vector of a named
:class:`~.layout.Layout`. It is the one definition of a built-in
controller's sample (the controller object, a
:class:`~.controller.LawController`, holds its options and gains), written
with the symbolic model functions (:mod:`prr_dyn.symbolic.reduced`:
closure, H C G, Slotine-Li and momentum regressors;
:mod:`prr_dyn.symbolic.step`: task Jacobian). The closure's warm start
``q_guess`` is part of the state and is chained through the sample's model
queries in order, so that every evaluation (CasADi's, the compiled loop's,
the exported C) solves the same Newton problems from the same starting
points.

Every law's state begins with the two velocity estimators of
:class:`~prr_dyn.control.base.Controller` (of the reading and of the error
e = q_d − y, :class:`~prr_dyn.control.base.VelocityEstimator`) and the
closure warm start; its parameters with their coefficient α, (1 − α)/Δt,
Δt, the force limit, the model's armature and the neutral configuration
(the cold start when a warm start fails, as ``ControllerModel.closure``).
The log always holds ``model_ok`` = 1 iff every closure solve of the
sample converged (the Python loop raises ``ClosureError`` from it) and
``v``, the velocity estimate of the reading.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .layout import Layout

__all__ = ["Law", "LawSpec", "SymbolicModel", "reference_layout", "reference_rows", "build_law",
           "friction_blocks", "friction_params", "friction_feedforward"]


def friction_blocks(ctrl) -> list:
    """Parameter blocks of the declared drive friction a controller feeds
    forward (``ctrl.friction``, :func:`~prr_dyn.control.base.feedforward_friction`),
    none without: its values are parameters (a new friction costs no compile)."""
    if getattr(ctrl, "friction", None) is None:
        return []
    n = ctrl.n
    return [("fr_viscous", n, "N s/m | N m s/rad", "fed-forward viscous friction b"),
            ("fr_coulomb", n, "N | N m", "fed-forward Coulomb friction F_c"),
            ("fr_static", n, "N | N m", "fed-forward static friction F_s"),
            ("fr_stribeck", n, "m/s | rad/s", "Stribeck velocity v_s"),
            ("fr_smoothing", n, "m/s | rad/s", "smoothing velocity of tanh")]


def friction_params(ctrl) -> dict:
    """Values of :func:`friction_blocks`."""
    fr = getattr(ctrl, "friction", None)
    if fr is None:
        return {}
    return {"fr_viscous": fr.viscous, "fr_coulomb": fr.coulomb, "fr_static": fr.static,
            "fr_stribeck": fr.stribeck_velocity, "fr_smoothing": fr.smoothing}


def friction_feedforward(ctrl, tau, v, p):
    """τ + f̂(v), f̂ the fed-forward friction at the velocity estimate v
    (:meth:`~prr_dyn.model.friction.DriveFriction.force`, the same formula),
    or τ itself (untouched) if the controller feeds none forward."""
    from prr_dyn.model.friction import friction_force
    if getattr(ctrl, "friction", None) is None:
        return tau
    return tau + friction_force(v, p["fr_viscous"], p["fr_coulomb"], p["fr_static"],
                                p["fr_stribeck"], p["fr_smoothing"])


def reference_layout(n: int, m: int) -> Layout:
    """The reference sample (:class:`~prr_dyn.reference.trajectory.ReferenceSample`)
    as a flat vector."""
    return Layout("reference", [
        ("t", 1, "s", "sample time t_k"),
        ("q", n, "m | rad", "desired joint position q_d"),
        ("dq", n, "m/s | rad/s", "desired joint velocity"),
        ("ddq", n, "m/s^2 | rad/s^2", "desired joint acceleration at t_k"),
        ("ddq_hold", n, "m/s^2 | rad/s^2", "mean desired acceleration over [t_k, t_k+1)"),
        ("Jp", (n, m), "1 | m/rad", "J_p^d = J_x^-1 at the desired pose (4.7)")])


def reference_rows(reference) -> np.ndarray:
    """(N, size) rows of :func:`reference_layout` for every sample of a
    :class:`~prr_dyn.reference.trajectory.Reference`."""
    cached = reference.__dict__.get("_law_rows")
    if cached is not None and cached[0] == reference.q.shape:
        return cached[1]
    N, n = reference.q.shape
    Jp = np.asarray(reference.Jp, float)
    rows = np.column_stack([reference.t, reference.q, reference.dq, reference.ddq,
                            reference.ddq_hold, Jp.transpose(0, 2, 1).reshape(N, -1)])
    reference.__dict__["_law_rows"] = (reference.q.shape, rows)      # the arrays are not modified
    return rows


_FALLBACK = {}


def _closure_with_fallback(funcs, neutral_dim: int):
    """closure(q_a, q_guess, q_neutral) -> (q, converged): Newton from the
    guess, and only if that fails from q_neutral (one branch evaluated)."""
    key = id(funcs)
    if key not in _FALLBACK:
        n = funcs.closure.size1_in(0)
        qa, qg, q0 = ca.MX.sym("q_a", n), ca.MX.sym("q_guess", neutral_dim), ca.MX.sym("q0", neutral_dim)
        q1 = ca.MX.sym("q1", neutral_dim)
        keep = ca.Function("closure_keep", [qa, q1, q0], [q1, ca.MX(1)])
        qc, _, okc = funcs.closure(qa, q0)
        cold = ca.Function("closure_cold", [qa, q1, q0], [qc, okc])
        branch = ca.Function.if_else("closure_branch", keep, cold)
        qw, _, okw = funcs.closure(qa, qg)
        q, ok = branch(okw == 1, qa, qw, q0)
        _FALLBACK[key] = (funcs, ca.Function("closure_fallback", [qa, qg, q0], [q, ok],
                                             ["q_a", "q_guess", "q_neutral"], ["q", "converged"]))
    return _FALLBACK[key][1]


class SymbolicModel:
    """:class:`~prr_dyn.control.base.ControllerModel` on CasADi symbols: the
    same queries, each solving the closure from the current warm start
    ``guess`` and moving it to the solution (as the reference does)."""

    def __init__(self, res, mech, guess, armature, neutral):
        from prr_dyn.symbolic.step import symbolic_step
        self.funcs = res.funcs
        self.task_fun = symbolic_step(res.step, mech, res.funcs).task
        self.guess, self.armature, self.neutral = guess, armature, neutral
        self._fb = _closure_with_fallback(self.funcs, guess.shape[0])
        self.oks = []
        self._last = None

    def closure(self, q_a):
        """q at q_a from the warm start. A second query at the same q_a right
        after a solve reuses its q: Newton from a converged start returns the
        start unchanged (bitwise: the residual test precedes any step), so the
        repeated solve is skipped."""
        if self._last is not None and self._last[0] is q_a and self._last[1] is self.guess:
            return self.guess
        q, ok = self._fb(q_a, self.guess, self.neutral)
        self.oks.append(ok)
        self.guess = q
        self._last = (q_a, q)
        return q

    def hcg(self, q_a, dq_a):
        q = self.closure(q_a)
        H, C, G = self.funcs.hcg(q, dq_a)
        return H + ca.diag(self.armature), C, G

    def inverse_dynamics(self, q_a, dq_a, ddq_a):
        q = self.closure(q_a)
        return self.funcs.inverse_dynamics(q, dq_a, ddq_a) + self.armature * ddq_a

    def slotine_li(self, q_a, dq_a, u, du):
        q = self.closure(q_a)
        return self.funcs.Y_slotine_li(q, dq_a, u, du)

    def h_c_g(self, q_a, dq_a, u, du):
        """(H + diag(armature)) u̇ + C(q, q̇) u + G with the model's π: the
        Slotine-Li regressor (5.7) times π, inlined (cheaper than forming
        H and C; equal to H u̇ + C u + G of :meth:`hcg` to round-off)."""
        q = self.closure(q_a)
        pi0 = self.funcs.pi
        f = _set_function(self.funcs, "Y_slotine_li", np.zeros((pi0.size, 0)), pi0)
        return f(q, dq_a, u, du)[1] + self.armature * du

    def slotine_li_set(self, q_a, dq_a, u, du, E, pi_fixed):
        """(Y E, Y π_fixed) of the Slotine-Li regressor (5.7) for a parameter
        set π = E θ + π_fixed: one SX function, the regressor inlined so that
        only the columns E uses are computed."""
        q = self.closure(q_a)
        return _set_function(self.funcs, "Y_slotine_li", E, pi_fixed)(q, dq_a, u, du)

    def momentum_set(self, q, dq_a, E, pi_fixed):
        """(Y_p E, Y_p π_fixed, Y_b E, Y_b π_fixed) of the momentum regressors
        at a closed configuration q (the prediction term's, (2.7) momentum form)."""
        return _set_function(self.funcs, ("Y_momentum", "Y_momentum_bias"), E, pi_fixed)(q, dq_a)

    def jacobian_p(self, q_a):
        q = self.closure(q_a)
        return _jacobian_p_function(self.task_fun)(q)

    def converged(self):
        ok = ca.MX(1)
        for o in self.oks:
            ok = ca.fmin(ok, o)
        return ok


_SETS = {}


def _set_function(funcs, names, E, pi_fixed) -> ca.Function:
    """(inputs of funcs.<name>) -> (Y E, Y π_fixed) for each name (one SX
    function, the regressors inlined: shared kinematics computed once, only
    the columns E uses kept)."""
    import hashlib
    names = (names,) if isinstance(names, str) else tuple(names)
    E, pi_fixed = np.asarray(E, float), np.asarray(pi_fixed, float)
    key = (id(funcs), names, hashlib.sha256(E.tobytes() + pi_fixed.tobytes()).hexdigest())
    if key not in _SETS:
        first = getattr(funcs, names[0])
        ins = first.sx_in()
        outs, labels = [], []
        for name in names:
            Y = getattr(funcs, name).call(ins)[0]
            outs += [ca.mtimes(Y, ca.sparsify(ca.DM(E))), ca.mtimes(Y, ca.sparsify(ca.DM(pi_fixed)))]
            labels += [f"{name}_E", f"{name}_pi_fixed"]
        _SETS[key] = (funcs, ca.Function("_".join(names) + "_set", ins,
                                         [ca.densify(o) for o in ca.cse(outs)],
                                         first.name_in(), labels))
    return _SETS[key][1]


_JP = {}


def _jacobian_p_function(task_fun) -> ca.Function:
    """J_p(q) = J_x(q)⁻¹ (4.7) from the step's ``task`` function, inlined as SX
    so that the pose and J̇_x q̇ outputs are not computed."""
    key = id(task_fun)
    if key not in _JP:
        q = ca.SX.sym("q", task_fun.size1_in(0))
        Jx = task_fun(q, ca.DM.zeros(task_fun.size1_in(1)))[1]
        _JP[key] = (task_fun, ca.Function("jacobian_p", [q], [ca.densify(ca.cse(ca.inv(Jx)))],
                                          ["q"], ["Jp"]))
    return _JP[key][1]


def estimator_update(alpha, gain, x_prev, v_prev, x):
    """One :meth:`~prr_dyn.control.base.VelocityEstimator.update`:
    v = α v_prev + (1 − α)/Δt · (x − x_prev), same operation order."""
    return alpha * v_prev + gain * (x - x_prev)


class LawSpec:
    """How one controller class becomes a law: its own state, parameter and
    log blocks, the symbolic sample, and packing from / to the Python
    object. Subclasses set ``name`` and implement the methods."""
    name = ""

    def unsupported(self, ctrl):
        """Why this law cannot follow ``ctrl`` (an option it cannot express),
        or None; the controller is then refused with this reason."""
        return None

    def uncompiled(self, ctrl):
        """Why this law is not compiled into the simulation loop (e.g. too
        large to compile in the build budget), or None; it then runs in the
        Python loop, evaluated by CasADi."""
        return None

    def key(self, ctrl) -> tuple:
        """Everything structural (dimensions, options that change the graph)."""
        return ()

    def blocks(self, ctrl) -> tuple:
        """(state blocks, parameter blocks, log blocks) of this law."""
        return [], [], []

    def sample(self, ctrl, x, y, dy, e, de, r, p, model):
        """(τ, {state: next}, {log: value}); e = q_d − y, de its estimate."""
        raise NotImplementedError

    def initial(self, ctrl, y0, r, p, model) -> dict:
        """This law's state blocks after ``reset`` at the first reading y0
        (symbolic); default all zero."""
        return {}

    def params(self, ctrl) -> dict:
        return {}

    def load(self, ctrl, x: dict, logs: dict) -> None:
        """Write the final state (and per-sample logs, (N, ...)) back into ``ctrl``."""


@dataclass
class Law:
    """A compiled sample law (module docstring) with its layouts."""
    name: str
    function: ca.Function
    state: Layout
    params: Layout
    ref: Layout
    log: Layout
    spec: LawSpec
    key: tuple
    init: ca.Function = None

    # -- numpy side ----------------------------------------------------------
    def params_of(self, ctrl) -> np.ndarray:
        c = ctrl
        base = {"alpha": c.velocity.alpha, "vgain": c.velocity._gain, "dt": c.dt,
                "force_limit": c.force_limit,
                "armature": c.model.armature, "neutral": c.context.mech.neutral}
        return self.params.pack(base | self.spec.params(ctrl))

    def state_of(self, ctrl) -> np.ndarray:
        """The law state of ``ctrl`` after its ``reset`` (its ``init``), a copy."""
        return np.array(ctrl.law_state, float)

    def load(self, ctrl, x, logs=None, t=None) -> None:
        """Put the state vector ``x`` (and the (N, log size) ``logs`` of the
        samples at times ``t``) back into ``ctrl``."""
        s = self.state.unpack(x)
        ctrl.velocity.y, ctrl.velocity.v = s["y_prev"], s["v"]
        ctrl.error_velocity.y, ctrl.error_velocity.v = s["e_prev"], s["de"]
        ctrl.model._guess[:] = s["q_guess"]
        lg = {} if logs is None else {k: self.log.columns(logs, k) for k in self.log.names()}
        if logs is not None:
            lg["t"] = t
        self.spec.load(ctrl, s, lg)


def build_law(spec: LawSpec, ctrl, res) -> Law:
    """The :class:`Law` of controller ``ctrl`` (resources ``res`` of its mechanism)."""
    mech = ctrl.context.mech
    n, nq, m = mech.n, mech.model.nq, len(mech.task_coordinates)
    s_blocks, p_blocks, l_blocks = spec.blocks(ctrl)
    state = Layout("state", [
        ("y_prev", n, "m | rad", "last encoder reading (velocity estimator)"),
        ("v", n, "m/s | rad/s", "velocity estimate of the reading"),
        ("e_prev", n, "m | rad", "last error q_d - y (error-rate estimator)"),
        ("de", n, "m/s | rad/s", "estimate of the rate of q_d - y"),
        ("q_guess", nq, "m | rad", "closure warm start: full configuration of the last solve "
         "(nq coordinates: a ball joint's unit quaternion)")]
        + list(s_blocks))
    params = Layout("params", [
        ("alpha", 1, "1", "velocity low-pass coefficient exp(-2 pi f_c dt)"),
        ("vgain", 1, "1/s", "(1 - alpha)/dt"),
        ("dt", 1, "s", "sample period"),
        ("force_limit", n, "N | N m", "drive force limit (the drive clips)"),
        ("armature", n, "kg | kg m^2", "reflected motor inertia in the model"),
        ("neutral", nq, "m | rad", "closure cold start")] + list(p_blocks))
    ref = reference_layout(n, m)
    log = Layout("log", [("model_ok", 1, "1", "1 iff every closure solve converged"),
                         ("v", n, "m/s | rad/s", "velocity estimate of the reading")]
                 + list(l_blocks))
    X, Y, R, P = (ca.MX.sym(k, lay.size) for k, lay in
                  (("x", state), ("y", Layout("y", [("y", n)])), ("r", ref), ("p", params)))
    x, r, p = state.split(X), ref.split(R), params.split(P)
    model = SymbolicModel(res, ctrl.context.mech, x["q_guess"], p["armature"], p["neutral"])
    dy = estimator_update(p["alpha"], p["vgain"], x["y_prev"], x["v"], Y)
    e = r["q"] - Y
    de = estimator_update(p["alpha"], p["vgain"], x["e_prev"], x["de"], e)
    tau, nxt, lg = spec.sample(ctrl, x, Y, dy, e, de, r, p, model)
    nxt = {"y_prev": Y, "v": dy, "e_prev": e, "de": de, "q_guess": model.guess} | nxt
    lg = {"model_ok": model.converged(), "v": dy} | lg
    f = ca.Function(f"law_{spec.name}", [X, Y, R, P], [ca.densify(tau), state.join(nxt), log.join(lg)],
                    ["x", "y", "r", "p"], ["tau", "x_next", "log"])
    return Law(spec.name, f, state, params, ref, log, spec, (spec.name, n, nq, m) + tuple(spec.key(ctrl)),
               _init_function(spec, ctrl, res, state, ref, params))


def _init_function(spec, ctrl, res, state, ref, params) -> ca.Function:
    """init(y0, r0, p, q_guess) -> x0: the state after the controller's
    ``reset(t0, y0, r0)`` with the closure warm start q_guess (the
    reference's first closed configuration, or the neutral one)."""
    n, nq = ctrl.n, ctrl.context.mech.model.nq
    Y0, R0, P, G0 = ca.MX.sym("y0", n), ca.MX.sym("r0", ref.size), ca.MX.sym("p", params.size), \
        ca.MX.sym("q_guess", nq)
    r, p = ref.split(R0), params.split(P)
    model = SymbolicModel(res, ctrl.context.mech, G0, p["armature"], p["neutral"])
    own = spec.initial(ctrl, Y0, r, p, model)
    x0 = {"y_prev": Y0, "v": ca.MX.zeros(n), "e_prev": r["q"] - Y0, "de": ca.MX.zeros(n),
          "q_guess": model.guess}
    for b in state.blocks:
        if b.name not in x0:
            x0[b.name] = own.get(b.name, ca.MX.zeros(*b.shape))
    return ca.Function(f"init_{spec.name}", [Y0, R0, P, G0], [state.join(x0), ca.densify(model.converged())],
                       ["y0", "r0", "p", "q_guess"], ["x0", "model_ok"])
