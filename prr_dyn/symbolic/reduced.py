"""Symbolic (CasADi) dynamics of a closed chain in actuated coordinates.

Built on :mod:`prr_dyn.symbolic.tree` (RNEA on CasADi symbols driven by the
``pin.Model``'s data) and on the :class:`~prr_dyn.model.mechanism.Mechanism`'s loop
anchor frames. Nothing here knows which mechanism it holds.

Closure (thesis ch. 2, (2.6)). Forward kinematics of the anchor frames
(:func:`frame_placement`) gives the residual, identical to
:func:`prr_dyn.model.closure.residual`::

    Φ(q) = p_pred(q) − p_succ(q)                 (m, world axes)
           [+ log₃(R_pred R_succᵀ)  (rad) for a frame closure]
    K    = ∂Φ(q ⊕ δ)/∂δ|₀ = ∂Φ/∂q · Q(q)         (tangent: rows × nv; q has
                                                  nq entries, a ball's quaternion,
                                                  :mod:`prr_dyn.symbolic.lie`)

Rows of K that are identically zero (the out-of-plane rows of a planar
mechanism) are found once, at build time, structurally and numerically at
the neutral configuration and random ones, and dropped; the kept rows K_r
must have full column rank in the passive coordinates (checked at load by
the Mechanism). The passive blocks are then solved exactly: a square K_r,p
by CasADi's symbolic QR, a taller one by least squares through a thin QR.

Reduced model (ch. 2, natural orthogonal complement), from a *consistent*
full state (q with Φ(q) = 0, actuated velocity q̇_a; the closure is not
solved inside these functions)::

    T   = ∂q/∂q_a = [I; −K_p⁺K_a]                 K T = 0
    v   = T q̇_a
    K̇   = ∂(K v)/∂q (symmetry of ∂²Φ; with ball joints K's rate along q̇ = Q(q) v)
    Ṫ_p = −K_p⁺ K̇ T,  Ṫ_a = 0
    H   = Tᵀ M T                                  (2.8)
    C   = Tᵀ (M Ṫ + C_tree T)                     (2.9)
    G   = Tᵀ g                                    (2.7)
    Y π = H q̈_a + C q̇_a + G                       Y = Tᵀ Y_tree(q, v, T q̈_a + Ṫ q̇_a)
    Y_SL π = H u̇ + C(q, q̇) u + G                  Slotine-Li form, (5.7)
    Y_p π = H q̇_a,  Y_b π = G − Cᵀ q̇_a            τ = d/dt(Y_p π) + Y_b π
                                                  (Ḣ = C + Cᵀ), for the
                                                  filtered regressor

with M, C_tree (Christoffel, Ṁ = C_tree + C_treeᵀ), g and Y_tree the tree's
(:func:`prr_dyn.symbolic.tree.tree_functions`). π are the standard inertial
parameters of the tree, 10 per body (see :mod:`prr_dyn.symbolic.tree`).
Y excludes the armature term Tᵀ diag(armature) (T q̈_a + Ṫ q̇_a), as
Pinocchio's regressor does (zero for the built-in mechanisms).

All functions (:class:`ReducedFunctions`) are SX ``casadi.Function`` s with
named inputs and outputs, dense outputs, SI units.

The plant's variant (``reduced_functions(mech, geometry=True)``) takes the
geometric calibration errors γ (:mod:`prr_dyn.model.geometry`) as the last
input ``geometry`` of every function: each joint placement and loop anchor
placement M is M · δM(γ) (:func:`prr_dyn.symbolic.placements.perturb`), so
Φ, K, the closure, T, Ṫ, H, C, G and the regressors are those of the
perturbed mechanism, for any γ, from one build. The rows kept are those of
the nominal mechanism (γ = 0); γ must keep the dropped rows at zero (for a
planar mechanism the unmodelled out-of-plane entries are structural zeros,
``GeometryLayout.active``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from prr_dyn import cache as _cache
from prr_dyn.errors import InputValueError, MobilityError
from prr_dyn.model import closure as _closure
from prr_dyn.model.geometry import layout as _geometry_layout

from . import lie, tree
from .newton import NEWTON_ITERATIONS, closure_function
from .newton import solve as _solve
from .placements import frame_placement, joint_placements, log3
from .se3 import modelled

__all__ = ["ReducedFunctions", "reduced_functions", "twist_shaping", "actuated_shaping", "frame_placement",
           "joint_placements", "log3", "NEWTON_ITERATIONS", "ROW_TOLERANCE"]

#: A row of K is "identically zero" if no entry exceeds this, relative to
#: max |K|, at the neutral and at random configurations.
ROW_TOLERANCE = 1e-12


# --------------------------------------------------------------------------
# the functions
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class ReducedFunctions:
    """Named casadi Functions of a mechanism's closure and reduced dynamics.

    Inputs: ``q`` the full tree configuration (nq,) [m | rad | unit
    quaternion of a ball joint, :mod:`prr_dyn.symbolic.lie`], consistent
    (Φ(q) = 0) except for ``phi``, ``K`` and ``closure``; ``dq_a`` actuated
    velocities (n,) [m/s | rad/s]; ``ddq_a``, ``u``, ``du``, ``tau_a`` likewise
    (u [m/s | rad/s], du [m/s² | rad/s²], tau_a [N | N m]).

    =================  ===============================  =====================
    name               inputs → outputs                 thesis
    =================  ===============================  =====================
    phi                q → phi (rows)                   (2.6) closure residual
    K                  q → K (rows × nv)                constraint Jacobian (tangent)
    closure            q_a, q_guess → q, residual,      Newton from q_guess
                       converged
    T                  q, dq_a → T, Tdot                twist-shaping matrix
    hcg                q, dq_a → H, C, G                (2.7)-(2.9)
    Y                  q, dq_a, ddq_a → Y (n × n_pi)    Y π = H q̈ + C q̇ + G
    Y_slotine_li       q, dq_a, u, du → Y (n × n_pi)    Y π = H u̇ + C u + G, (5.7)
    Y_momentum         q, dq_a → Y (n × n_pi)           Y π = H q̇_a
    Y_momentum_bias    q, dq_a → Y (n × n_pi)           Y π = G − Cᵀ q̇_a
    inverse_dynamics   q, dq_a, ddq_a → tau_a           (2.7)
    forward_dynamics   q, dq_a, tau_a → ddq_a           H⁻¹(τ − C q̇ − G)
    =================  ===============================  =====================

    hcg, inverse_dynamics and forward_dynamics use the model's own π
    (``pi``, embedded as constants); Y and Y_slotine_li multiply any π.
    ``rows`` are the indices of the closure rows kept (non-zero rows of K).
    ``geometry``: every function takes γ as its last input (module docstring).
    """

    phi: ca.Function
    K: ca.Function
    closure: ca.Function
    T: ca.Function
    hcg: ca.Function
    Y: ca.Function
    Y_slotine_li: ca.Function
    Y_momentum: ca.Function
    Y_momentum_bias: ca.Function
    inverse_dynamics: ca.Function
    forward_dynamics: ca.Function
    pi: np.ndarray
    rows: np.ndarray
    tolerance: float
    names: tuple = field(default=("closure", "hcg", "Y", "Y_slotine_li", "forward_dynamics",
                                  "inverse_dynamics", "Y_momentum", "Y_momentum_bias", "T",
                                  "phi", "K"))
    geometry: bool = False

    def functions(self) -> dict:
        """name → casadi.Function, in export order."""
        return {k: getattr(self, k) for k in self.names}


def _residual(mech, oMi, gamma=None):
    out = []
    lay = _geometry_layout(mech) if gamma is not None else None

    def delta(f):
        return None if lay is None else gamma[lay.frame_slice(f)]

    for lf in mech.loop_frames:
        Rp, pp = frame_placement(mech.model, oMi, lf.pred_frame, delta(lf.pred_frame))
        Rs, ps = frame_placement(mech.model, oMi, lf.succ_frame, delta(lf.succ_frame))
        out.append(pp - ps)
        if lf.kind == "frame":
            out.append(log3(ca.mtimes(Rp, Rs.T)))
    return ca.vertcat(*out) if out else ca.SX(0, 1)


def twist_shaping(model, q, Kr, dq, independent, dependent):
    """T = ∂q/∂q_i and Ṫ (SX, nv × n) of the split (q_i, q_d) at a consistent
    q (thesis ch. 2, the natural orthogonal complement in any independent
    coordinates; the actuated split is q_i = q_a)::

        T_i = I,  T_d = −K_d⁺ K_i                 K T = 0
        K̇ = ∂(K v)/∂q (v = T q̇_i; symmetry of ∂²Φ; with ball joints K's rate along q̇ = Q(q) v)
        Ṫ_i = 0,  Ṫ_d = −K_d⁺ K̇ T

    ``Kr`` the kept rows of the tangent K (rows × nv) at the symbol ``q``,
    ``dq`` the independent velocities (n,; None: T only, Ṫ None, and
    ``q`` may be an expression), ``independent`` / ``dependent``
    velocity indices. A block-diagonal K_d (one block per leg,
    :mod:`prr_dyn.model.coordinates`) keeps its blocks through CasADi's
    sparse symbolic QR."""
    nv, n = model.nv, len(independent)
    T = ca.SX(nv, n)
    for k, i in enumerate(independent):
        T[i, k] = 1
    if dependent:
        Td = -_solve(Kr[:, dependent], Kr[:, independent])
        for k, i in enumerate(dependent):
            T[i, :] = Td[k, :]
    if dq is None:
        return T, None
    v = ca.mtimes(T, dq)
    w = ca.SX.sym("w", nv)
    # K̇ = ∂(K w)/∂q |_(w = v) by the symmetry of ∂²Φ; on the group (ball joints)
    # ∂²Φ(q ⊕ δ)/∂δ² is not symmetric: K̇ is then K's rate along q̇ = Q(q) v
    if not dependent:
        Kdot = ca.SX(0, nv)
    elif model.nq == nv:
        Kdot = ca.substitute(ca.jacobian(ca.mtimes(Kr, w), q), w, v)
    else:
        Kdot = lie.rate(model, Kr, q, v)
    Tdot = ca.SX(nv, n)
    if dependent:
        Tdd = -_solve(Kr[:, dependent], ca.mtimes(Kdot, T))
        for k, i in enumerate(dependent):
            Tdot[i, :] = Tdd[k, :]
    return T, Tdot


def actuated_shaping(mech, q, Kr, dq_a):
    """T = ∂q/∂q_a and Ṫ (SX, nv × n) at a consistent q: :func:`twist_shaping`
    of the actuated split, or, where the loops decouple
    (:func:`prr_dyn.model.coordinates.independent_coordinates`: one block
    of K_d per leg), through that split: with T_i, Ṫ_i of q_i, T_a = T_i[actuated]
    and q̇_i = T_a⁻¹ q̇_a,

        T = T_i T_a⁻¹,   Ṫ = (Ṫ_i − T Ṫ_a) T_a⁻¹   (Ṫ_a = Ṫ_i[actuated])

    (differentiate T T_a = T_i), the same matrices by per-leg solves and one
    n × n solve instead of solves on the coupled K_p."""
    from prr_dyn.model.coordinates import independent_coordinates
    model = mech.model
    ia, ip = [int(i) for i in mech.idx_a], [int(i) for i in mech.idx_p]
    split, _ = independent_coordinates(mech)
    if split is None:
        return twist_shaping(model, q, Kr, dq_a, ia, ip)
    n = mech.n
    dq_i = ca.SX.sym("dq_i", n)
    Ti, Tdi = twist_shaping(model, q, Kr, dq_i, [int(i) for i in split.independent],
                            [int(i) for i in split.dependent])
    Tinv = ca.solve(Ti[ia, :], ca.SX.eye(n))
    T = ca.mtimes(Ti, Tinv)
    Tdi = ca.substitute(Tdi, dq_i, ca.mtimes(Tinv, dq_a))
    return T, ca.mtimes(Tdi - ca.mtimes(T, Tdi[ia, :]), Tinv)


def _kept_rows(mech, phi_fun, K_sx) -> np.ndarray:
    """Rows of K that are not identically zero (structurally or numerically)."""
    nrows = K_sx.shape[0]
    structural = [i for i in range(nrows) if K_sx[i, :].nnz() > 0
                  and not all(K_sx[i, j].is_zero() for j in range(K_sx.shape[1]))]
    Kf = ca.Function("K", [phi_fun.sx_in(0)], [K_sx])
    rng = np.random.default_rng(0)
    qs = [mech.neutral] + [pin.integrate(mech.model, mech.neutral, rng.uniform(-0.3, 0.3, mech.model.nv))
                           for _ in range(4)]
    Ks = np.array([np.array(Kf(q)) for q in qs])
    peak = np.abs(Ks).max(axis=(0, 2))
    scale = max(peak.max(), 1e-300) if peak.size else 1.0
    return np.array([i for i in structural if peak[i] > ROW_TOLERANCE * scale], int)


def _function(name, ins, outs):
    return ca.Function(name, [x for _, x in ins], [ca.densify(ca.cse(y)) for _, y in outs],
                       [k for k, _ in ins], [k for k, _ in outs])


def reduced_functions(mech, *, newton_iterations: int = NEWTON_ITERATIONS,
                      closure_method: str = "rootfinder", geometry: bool = False) -> ReducedFunctions:
    """The :class:`ReducedFunctions` of a :class:`~prr_dyn.model.mechanism.Mechanism`.

    Building takes a few hundred ms for the built-in mechanisms; the result
    is serialized into the cache (:mod:`prr_dyn.cache`, ``casadi.Function.save``)
    and loaded from there in tens of ms by later calls and processes.
    ``newton_iterations`` bounds the closure's Newton iterations;
    ``closure_method`` is "rootfinder" (early exit) or "unrolled" (see
    :func:`prr_dyn.symbolic.newton.closure_function`). ``geometry``: the plant's variant, every
    function with the calibration errors γ as last input (module docstring).
    """
    if newton_iterations < 1:
        raise InputValueError(f"newton_iterations must be >= 1, got {newton_iterations}")
    if closure_method not in ("rootfinder", "unrolled"):
        raise InputValueError(f"closure_method must be 'rootfinder' or 'unrolled', got {closure_method!r}")
    key = _cache.key(model=_cache.model_hash(mech), casadi=ca.__version__,
                     source=_cache.source_fingerprint(), newton=int(newton_iterations),
                     closure=closure_method, geometry=bool(geometry))
    directory = _cache.cache_dir() / f"reduced_{key}"
    names = ReducedFunctions.__dataclass_fields__["names"].default
    try:
        fns, meta = _cache.load_functions(directory, names)
        return ReducedFunctions(**fns, pi=np.array(meta["pi"], float), rows=np.array(meta["rows"], int),
                                tolerance=float(meta["tolerance"]), geometry=bool(geometry))
    except (OSError, RuntimeError, ValueError, KeyError):
        pass
    funcs = _build(mech, newton_iterations, closure_method, bool(geometry))
    _cache.save_functions(directory, funcs.functions(), {"pi": funcs.pi.tolist(), "rows": funcs.rows.tolist(),
                                                         "tolerance": funcs.tolerance})
    return funcs


def _build(mech, newton_iterations: int, closure_method: str, geometry: bool = False) -> ReducedFunctions:
    model = mech.model
    nv, n = model.nv, mech.n
    ip = [int(i) for i in mech.idx_p]
    tf = tree.tree_functions(model, geometry=geometry)
    pi0 = tf.pi0
    n_pi = pi0.size

    q = ca.SX.sym("q", model.nq)
    lay = _geometry_layout(mech)
    gam = ca.SX.sym("geometry", lay.size) if geometry else None
    gu = modelled(gam, lay.active) if geometry else None         # unmodelled entries: zeros
    gj = gu[:6 * (model.njoints - 1)] if geometry else None      # the joints' part
    tg = [gj] if geometry else []                                # extra input of tf's functions
    phi = _residual(mech, joint_placements(model, q, gu), gu)
    K = lie.tangent_jacobian(model, phi, q)                      # ∂Φ(q ⊕ δ)/∂δ at δ = 0
    K0 = ca.substitute(K, gam, ca.DM.zeros(gam.shape[0])) if geometry else K   # rows of the nominal
    phi_fun = ca.Function("phi", [q], [ca.substitute(phi, gam, ca.DM.zeros(gam.shape[0]))
                                       if geometry else phi])
    rows = _kept_rows(mech, phi_fun, K0) if phi.shape[0] else np.zeros(0, int)
    Kr = K[[int(r) for r in rows], :] if rows.size else ca.SX(0, nv)
    if Kr.shape[0] < len(ip):
        raise MobilityError(f"{mech.name}: {Kr.shape[0]} non-zero closure rows cannot determine "
                            f"{len(ip)} passive coordinates")

    # T, Tdot at a consistent q
    dq_a = ca.SX.sym("dq_a", n)
    T, Tdot = actuated_shaping(mech, q, Kr, dq_a)
    v = ca.mtimes(T, dq_a)

    # tree quantities with the model's pi (constants) and with symbolic pi
    pi = ca.SX.sym("pi", n_pi)
    zero = ca.DM.zeros(nv)
    g0 = ca.DM.zeros(3)

    def tree_terms(p):
        M = tf.M(q, p, *tg)
        Ct = tf.C(q, v, p, *tg)
        g = tf.g(q, p, *tg)
        return M, Ct, g

    M, Ct, g = tree_terms(ca.DM(pi0))
    MT = ca.mtimes(M, T)
    H = ca.mtimes(T.T, MT)
    H = ca.triu(H) + ca.triu(H, False).T       # exactly symmetric
    C = ca.mtimes(T.T, ca.mtimes(M, Tdot) + ca.mtimes(Ct, T))
    G = ca.mtimes(T.T, g)

    ddq_a = ca.SX.sym("ddq_a", n)
    a = ca.mtimes(T, ddq_a) + ca.mtimes(Tdot, dq_a)
    Y = ca.mtimes(T.T, tf.Y(q, v, a, *tg))
    tau_id = ca.mtimes(T.T, tree.rnea(model, q, v, a, ca.DM(pi0), geometry=gj))

    # Slotine-Li: tau = T^T [M (T du + Tdot u) + C_tree(q, v) T u + g], linear in pi
    u, du = ca.SX.sym("u", n), ca.SX.sym("du", n)
    # C_tree(q, v) w = 1/2 (Mdot w + J w - J^T w), J = d(M v)/dq at fixed v, w
    # (tree.py's closed form, applied to a vector: O(nv) instead of O(nv^2)),
    # + 1/2 (M_b (v x w) + v x M_b w + w x M_b v) on the ball joints' blocks
    # (lie.py; M_b = M - diag(armature), the bodies' part)
    vs, ws = ca.SX.sym("vs", nv), ca.SX.sym("ws", nv)

    def M_times(x):                                                           # M x
        return tree.rnea(model, q, zero, x, pi, gravity=g0, geometry=gj)

    Mw, Mv = M_times(ws), M_times(vs)
    Cw = 0.5 * (lie.rate(model, Mw, q, vs) + lie.rate(model, Mv, q, ws)
                - lie.tangent_transpose_times(model, Mv, q, ws))
    arm = ca.DM(model.armature)
    if lie.balls(model):
        cb = lie.cross_blocks
        Cw = Cw + 0.5 * (M_times(cb(model, vs, ws)) - arm * cb(model, vs, ws)
                         + cb(model, vs, Mw - arm * ws) + cb(model, ws, Mv - arm * vs))
    Cw = ca.substitute(Cw, ca.vertcat(vs, ws), ca.vertcat(v, ca.mtimes(T, u)))
    Ma = tree.rnea(model, q, zero, ca.mtimes(T, du) + ca.mtimes(Tdot, u), pi, gravity=g0, geometry=gj)
    gp = tree.rnea(model, q, zero, zero, pi, geometry=gj)
    tau_sl = ca.mtimes(T.T, Ma + Cw + gp)
    Y_sl = ca.jacobian(tau_sl, pi)

    # momentum form, for the filtered (prediction) regressor of the composite
    # law: tau = d/dt(H dq_a) - C^T dq_a + G, since Hdot = C + C^T (ch. 2 (i)).
    # C^T dq_a = Tdot^T M v + T^T C_tree^T v,  C_tree^T v = 1/2 d(v^T M v)/dq |_v
    # (- v x M_b v on the ball joints' blocks)
    Y_mom = ca.jacobian(ca.mtimes(T.T, ca.substitute(Mv, vs, v)), pi)
    kin = lie.tangent_transpose_times(model, 0.5 * ca.dot(vs, Mv), q, ca.DM(1))
    if lie.balls(model):
        kin = kin - lie.cross_blocks(model, vs, Mv - arm * vs)
    kin = ca.substitute(kin, vs, v)
    CTv = ca.mtimes(Tdot.T, ca.substitute(Mv, vs, v)) + ca.mtimes(T.T, kin)
    Y_mb = ca.jacobian(ca.mtimes(T.T, gp) - CTv, pi)

    tau_a = ca.SX.sym("tau_a", n)
    bias = ca.mtimes(T.T, tree.rnea(model, q, v, ca.mtimes(Tdot, dq_a), ca.DM(pi0), geometry=gj))
    ddq = ca.solve(H, tau_a - bias)

    tol = _closure.CLOSURE_TOLERANCE * max(1.0, mech.characteristic_length)
    closure_fun = closure_function(mech, q, phi, Kr, rows, tol, newton_iterations, closure_method, gam)

    def _fun(name, ins, outs):                   # + the geometry input of the plant's variant
        return _function(name, ins + ([("geometry", gam)] if geometry else []), outs)

    return ReducedFunctions(
        phi=_fun("phi", [("q", q)], [("phi", phi)]),
        K=_fun("K", [("q", q)], [("K", K)]),
        closure=closure_fun,
        T=_fun("T", [("q", q), ("dq_a", dq_a)], [("T", T), ("Tdot", Tdot)]),
        hcg=_fun("hcg", [("q", q), ("dq_a", dq_a)], [("H", H), ("C", C), ("G", G)]),
        Y=_fun("Y", [("q", q), ("dq_a", dq_a), ("ddq_a", ddq_a)], [("Y", Y)]),
        Y_slotine_li=_fun("Y_slotine_li", [("q", q), ("dq_a", dq_a), ("u", u), ("du", du)],
                          [("Y", Y_sl)]),
        Y_momentum=_fun("Y_momentum", [("q", q), ("dq_a", dq_a)], [("Y", Y_mom)]),
        Y_momentum_bias=_fun("Y_momentum_bias", [("q", q), ("dq_a", dq_a)], [("Y", Y_mb)]),
        inverse_dynamics=_fun("inverse_dynamics", [("q", q), ("dq_a", dq_a), ("ddq_a", ddq_a)],
                              [("tau_a", tau_id)]),
        forward_dynamics=_fun("forward_dynamics", [("q", q), ("dq_a", dq_a), ("tau_a", tau_a)],
                              [("ddq_a", ddq)]),
        pi=pi0, rows=rows, tolerance=tol, geometry=geometry,
    )
