"""Compiled plant step and task kinematics for the simulator.

Built on :mod:`prr_dyn.symbolic.reduced` (closure solve, T, Ṫ) and
:mod:`prr_dyn.symbolic.tree` (RNEA with the inertial parameters π as an
input), for any mechanism the model core loads. The plant's functions take
the geometric calibration errors γ (:mod:`prr_dyn.model.geometry`; zeros:
the URDF's geometry) as their last input ``geometry`` and use the plant's
variant of the reduced functions (``reduced_functions(mech, geometry=True)``);
``task`` and ``model``, the controllers' queries, use the nominal geometry:
the controllers do not know the calibration errors.

``plant_fd(q, dq_a, tau_a, pi, armature, friction, geometry) -> ddq_a``
    Forward dynamics of the *plant* in actuated coordinates, (2.7) with the
    drive terms the rigid-body model does not hold::

        (H(q; π) + diag(armature)) q̈_a = τ_a − C(q, q̇_a; π) q̇_a − G(q; π) − f(q̇_a)

    H = Tᵀ M(q; π) T (2.8); C q̇_a + G = Tᵀ RNEA(q, T q̇_a, Ṫ q̇_a; π) (2.9),
    (2.7); f the drive friction per actuated joint
    (:func:`prr_dyn.model.friction.friction_force`: viscous, Coulomb,
    Stribeck, tanh-smoothed), the friction term that §3.3.3 adds to the
    left side of (2.7) when friction cannot be neglected. π and ``friction``
    (:data:`FRICTION_FIELDS`, 5n values: b, F_c, F_s, v_s, ε per joint;
    :func:`friction_vector`) are inputs so that the plant can carry what the
    controller's model lacks (a payload: ``ParameterSet.pi``; friction) and
    N plant variations cost no compile. ``q`` must be consistent (Φ(q) = 0).

``step(q_a, dq_a, q_guess, tau_a, pi, armature, friction, h, noise, resolution, geometry)``
    ``-> q_a⁺, dq_a⁺, q⁺, residual, velocity_residual, converged, y⁺``.
    One plant step of length ``h`` (s) under a constant (zero-order-hold)
    τ_a: ``substeps`` classical Runge-Kutta-4 steps of the ODE
    d/dt (q_a, q̇_a) = (q̇_a, plant_fd(closure(q_a), q̇_a, τ_a)) — the state is
    in actuated coordinates and every stage's forward dynamics is evaluated
    at the closed configuration of its own q_a, so the loop never drifts: a
    substep's start and the step's end by the convergent Newton solve
    (warm-started from ``q_guess``, then from the substep's prediction),
    the three inner stages by one Newton step from a second-order
    prediction (:func:`_rk4_substep`; measured at round-off).
    ``q⁺`` is the closed configuration at the end, ``residual`` = max |Φ(q⁺)| (m),
    ``velocity_residual`` = max |K(q⁺) T(q⁺) q̇_a⁺| (m/s), ``converged`` = 1 iff
    every convergent closure solve of the step converged and every inner
    stage's max |Φ| ≤ :data:`STAGE_TOLERANCE`·max(1, L), ``y⁺`` the encoder reading
    δ·⌊(q_a⁺ + noise)/δ + ½⌉ (δ = ``resolution``; δ = 0: no quantization).
    One call of the compiled library per control sample.

``model(q_a, dq_a, ddq_a, q_guess, armature) -> q, converged, H, C, G, tau_a``
    The controllers' model queries in one call: the closure at q_a
    (Newton from q_guess), then H + diag(armature) (2.8), C (2.9), G and the
    inverse dynamics τ_a = (H + diag(armature)) q̈_a + C q̇_a + G (2.7) with
    the URDF's π.

``task(q, dq_a) -> pose, J_x, Jdot_dq``
    Task pose of ``mech.task_frame`` reduced to ``mech.task_coordinates``
    (m; planar angles or rotation-vector components, rad, as
    :func:`prr_dyn.model.kinematics.task_pose`), the task
    Jacobian J_x = ∂pose/∂q · T (ẋ = J_x q̇_a; for the P-R-R J_x = J_p⁻¹ of
    (4.7)) and the velocity-product term J̇_x q̇_a (ẍ = J_x q̈_a + J̇_x q̇_a).
    Nominal geometry (the controllers' kinematics).

``plant_closure(q_a, q_guess, geometry) -> q, residual, converged``
    With ``plant_phi(q, geometry) -> residual`` and
    ``plant_pose(q, geometry) -> pose``: the plant's closure (the start of a run), max |Φ(q)| (m) and the task
    pose of the *true* geometry: the logged pose is the one a measurement
    of the real platform would give, so tracking errors in task space
    include the calibration errors the controllers do not know.

:func:`load_step` compiles them (the one compile path,
:mod:`prr_dyn.symbolic.build`) and returns them as a
:class:`~prr_dyn.symbolic.fast.Compiled`.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.model.coordinates import independent_coordinates
from prr_dyn.model.friction import friction_force
from prr_dyn.model.geometry import layout as geometry_layout
from prr_dyn.model.kinematics import pose_coordinates

from . import build, lie, newton, reduced, tree
from .codegen import c_prefix
from .fast import Compiled
from .se3 import modelled

__all__ = ["StepFunctions", "step_functions", "load_step", "symbolic_step", "DEFAULT_SUBSTEPS", "STEP_NAMES",
           "FRICTION_FIELDS", "friction_vector", "drive_friction_force"]

#: RK4 substeps per plant step. Between two control samples τ is constant
#: and the plant's own time scales are slow (reflected mass ~20 kg against
#: 8 N·s/m of damping), so one RK4 step per 1 ms sample already has a local
#: error of O(h⁵): on ch5-line (the fastest preset) one substep and eight
#: differ by 2.4e-12 m, six orders below the encoder's 1.5 µm count
#: (measured with convergent solves at every stage; the present step equals
#: that one to ≤ 2e-15 m, scripts/step_accuracy.py; tests/test_simulation.py
#: measures the order, scripts/bench_loop.py the cost).
#: Drive friction adds, near zero velocity, the rate F_s/(ε m) of its smoothed
#: Coulomb term (m ≥ the armature); a plant keeps h F_s/(ε m) below 1 (RK4 is
#: stable to 2.8; the lab profile's values: docs/plant.md).
DEFAULT_SUBSTEPS = 1

#: Newton steps of an inner RK4 stage's closure from its second-order
#: prediction (:func:`_rk4_substep`; the substeps' start and the step's end
#: keep the convergent solve). One suffices: the prediction is O((h|q̇_a|)³)
#: off, one quadratic step leaves O((h|q̇_a|)⁶), measured ≤ 4.2e-16 m on
#: the P-R-R presets at 1 kHz.
STAGE_NEWTON_STEPS = 1

#: An inner stage's closure counts as solved (the step's ``converged``) if
#: max |Φ| after its Newton step is ≤ this per metre of mechanism. Not the
#: closure tolerance (1e-14): the stage residual grows as (h|q̇_a|)⁶ and
#: passes 1e-14 near h|q̇_a| ≈ 4 mm (the P-R-R at 4 ms, 1 m/s), where the
#: RK4 step's own local error is ~1e-8; a stage error e changes the step by
#: O(h e), of higher order in h than RK4's O(h⁵), so a stage residual far
#: below 1e-10 is an integration error the step's truncation dominates, not
#: a loop gap (the end's convergent solve closes q⁺ to 1e-14). Above it the
#: prediction was too far for one step (h|q̇_a| ≳ 1 cm): not converged, the
#: simulator's ClosureError, instead of a silently wrong stage.
STAGE_TOLERANCE = 1e-10


#: The functions of :class:`StepFunctions`, in library order.
STEP_NAMES = ("plant_fd", "step", "task", "model", "plant_closure", "plant_phi", "plant_pose")

#: The blocks of the plant's ``friction`` input, n values each, in order
#: (the fields of :class:`~prr_dyn.model.friction.DriveFriction`).
FRICTION_FIELDS = ("viscous", "coulomb", "static", "stribeck_velocity", "smoothing")


def friction_vector(friction) -> np.ndarray:
    """The plant's ``friction`` input (5n,) of a
    :class:`~prr_dyn.model.friction.DriveFriction`: [b, F_c, F_s, v_s, ε]."""
    return np.concatenate([np.asarray(getattr(friction, k), float) for k in FRICTION_FIELDS])


def drive_friction_force(dq_a, friction):
    """f(q̇_a) (N | N m) from a ``friction`` input (5n,) (CasADi or numpy),
    :func:`prr_dyn.model.friction.friction_force` of its blocks."""
    n = dq_a.shape[0]
    b, fc, fs, vs, eps = (friction[k * n:(k + 1) * n] for k in range(len(FRICTION_FIELDS)))
    return friction_force(dq_a, b, fc, fs, vs, eps)


def _check_substeps(substeps) -> None:
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise InputValueError(f"substeps must be an integer >= 1, got {substeps!r}")


@dataclass(frozen=True)
class StepFunctions:
    """The casadi Functions (SX or MX) of the plant step and task kinematics."""
    plant_fd: ca.Function
    step: ca.Function
    task: ca.Function
    model: ca.Function
    plant_closure: ca.Function
    plant_phi: ca.Function
    plant_pose: ca.Function
    substeps: int

    def functions(self) -> dict:
        return {k: getattr(self, k) for k in STEP_NAMES}


def step_functions(mech, funcs: reduced.ReducedFunctions | None = None, *,
                   substeps: int = DEFAULT_SUBSTEPS, geometry: bool = True) -> StepFunctions:
    """Build the :class:`StepFunctions` of ``mech`` (a few hundred ms).

    ``geometry=False``: the ``step`` of a plant without calibration errors,
    its RK4 kernels built at γ = 0, where the calibration errors fold out
    (a 6-UPS's step: half the C, 40 % less time per call). Its ``geometry``
    input stays, for the same signature, and must be zero: a nonzero γ
    makes ``converged`` 0 (the callers choose the variant by γ,
    :meth:`prr_dyn.symbolic.resources.Resources.step_for`). The other
    functions take γ in both variants."""
    _check_substeps(substeps)
    nominal = not geometry
    funcs = funcs or reduced.reduced_functions(mech)
    plant = reduced.reduced_functions(mech, geometry=True)    # the plant's: γ last input
    model = mech.model
    nv, n = model.nv, mech.n
    n_pi = tree.N_PI * (model.njoints - 1)
    n_g = plant.phi.size1_in(1)
    tf = tree.tree_functions(model, geometry=True)

    # -- plant forward dynamics with pi, armature and friction as inputs ----
    q = ca.SX.sym("q", model.nq)              # nq ≥ nv: a ball joint's quaternion
    dq_a = ca.SX.sym("dq_a", n)
    tau = ca.SX.sym("tau_a", n)
    pi = ca.SX.sym("pi", n_pi)
    arm = ca.SX.sym("armature", n)
    fric = ca.SX.sym("friction", len(FRICTION_FIELDS) * n)
    gam = ca.SX.sym("geometry", n_g)
    gu = modelled(gam, geometry_layout(mech).active)    # the entries the plant models
    gj = gu[:6 * (model.njoints - 1)]
    T, Tdot = plant.T(q, dq_a, gam)
    M = tf.M(q, pi, gj)
    H = ca.mtimes(T.T, ca.mtimes(M, T))
    H = ca.triu(H) + ca.triu(H, False).T + ca.diag(arm)
    bias = ca.mtimes(T.T, tree.rnea(model, q, ca.mtimes(T, dq_a), ca.mtimes(Tdot, dq_a), pi, geometry=gj))
    # with F_c = F_s = 0 the friction is b q̇_a + tanh(·)·0 = b q̇_a exactly: the
    # viscous-only plant computes what it did with a damping input
    ddq = ca.solve(H, tau - bias - drive_friction_force(dq_a, fric))
    plant_fd = ca.Function("plant_fd", [q, dq_a, tau, pi, arm, fric, gam], [ca.cse(ddq)],
                           ["q", "dq_a", "tau_a", "pi", "armature", "friction", "geometry"], ["ddq_a"])

    # -- task kinematics (nominal: the controllers'; with γ: the plant's) -------
    plant_pose = ca.Function("plant_pose", [q, gam], [ca.densify(ca.cse(_pose(mech, q, gu)))],
                             ["q", "geometry"], ["pose"])
    plant_phi = ca.Function("plant_phi", [q, gam], [_max_abs(plant.phi(q, gam))], ["q", "geometry"],
                            ["residual"])
    T, Tdot = funcs.T(q, dq_a)
    pose = _pose(mech, q)
    # ẍ = J v̇ + J̇ v with J = ∂pose(q ⊕ δ)/∂δ (tangent, lie.py), v = T q̇_a,
    # v̇ = T q̈_a + Ṫ q̇_a: J̇_x q̇_a = (J w)˙|_{w = v} + J Ṫ q̇_a, from the FK and the
    # reduced Ṫ (differentiating J T through T's symbolic solve instead gives the
    # same value in 3-5× more code)
    J = lie.tangent_jacobian(model, pose, q)
    Jx = ca.mtimes(J, T)
    v = ca.mtimes(T, dq_a)
    w = ca.SX.sym("w", nv)
    Jdot_dq = (ca.substitute(ca.mtimes(lie.tangent_jacobian(model, ca.mtimes(J, w), q), w), w, v)
               + ca.mtimes(J, ca.mtimes(Tdot, dq_a)))
    task = ca.Function("task", [q, dq_a], [ca.densify(ca.cse(x)) for x in (pose, Jx, Jdot_dq)],
                       ["q", "dq_a"], ["pose", "J_x", "Jdot_dq"])

    # -- the RK4 stages' functions (SX, called, one copy each in the C): the
    # forward dynamics with T, Ṫ q̇_a and the stage's max |Φ| (one graph: shared
    # kinematics), the inner stages' closure (prediction + Newton step) and the
    # end's velocity constraint residual max |K T q̇_a| (the plant's); where the
    # loops decouple, the same ODE and stages by per-leg solves
    split, _ = independent_coordinates(mech)
    if split is not None:
        plant_fd_T, stage, vres = _structured_kernels(mech, plant, split, n_g, nominal)
    else:
        Tg, Tdotg = plant.T(q, dq_a, gam)
        vres = ca.Function("velocity_residual", [q, dq_a, gam],
                           [ca.mmax(ca.fabs(ca.mtimes(plant.K(q, gam), ca.mtimes(Tg, dq_a))))])
        fd_out = [ddq, Tg, ca.mtimes(Tdotg, dq_a), _max_abs(plant.phi(q, gam))]
        if nominal:
            fd_out = ca.substitute(fd_out, [gam], [ca.DM.zeros(n_g)])    # SX: the zeros fold out
        plant_fd_T = ca.Function("plant_fd_T", [q, dq_a, tau, pi, arm, fric, gam], ca.cse(fd_out))
        stage = _stage_closure(mech, plant, n_g, nominal=nominal)

    # -- RK4 step (MX: the substeps' start and the end solve the closure by a rootfinder)
    Q_a, V_a, Qg = ca.MX.sym("q_a", n), ca.MX.sym("dq_a", n), ca.MX.sym("q_guess", model.nq)
    Tau, Pi = ca.MX.sym("tau_a", n), ca.MX.sym("pi", n_pi)
    Arm, Fric, h = ca.MX.sym("armature", n), ca.MX.sym("friction", fric.shape[0]), ca.MX.sym("h")
    Noise, Res = ca.MX.sym("noise", n), ca.MX.sym("resolution")
    Gam = ca.MX.sym("geometry", n_g)
    oks = []
    ia = [int(i) for i in mech.idx_qa]

    # the closure at q_a: ``guess`` with q_a in place if that is closed (the
    # rule: the previous sample's q⁺, or the substep's prediction after its
    # Newton step), else the convergent solve from it. The rootfinder returns
    # such a guess bit for bit, after a Jacobian evaluation that the
    # conditional call skips (its branches are functions of their own
    # inputs: an expression's if_else would re-evaluate the whole step in it)
    qa_s, g_s, gam_s = ca.MX.sym("q_a", n), ca.MX.sym("q_guess", model.nq), ca.MX.sym("geometry", n_g)
    start_s = ca.MX(g_s)
    start_s[ia] = qa_s
    keep = ca.Function("closed_kept", [qa_s, g_s, gam_s], [ca.vertcat(start_s, 1)])
    qs_s, _, ok_s = plant.closure(qa_s, g_s, gam_s)
    solve = ca.Function("closed_solved", [qa_s, g_s, gam_s], [ca.vertcat(qs_s, ok_s)])
    r_s = plant.phi(start_s, gam_s)
    ready_s = 1
    for i in range(r_s.shape[0]):              # row by row: a NaN fails (as the rootfinder's)
        ready_s = ca.logic_and(ready_s, ca.fabs(r_s[i]) <= plant.tolerance)
    ready = ca.Function("closed_ready", [qa_s, g_s, gam_s], [ready_s])
    conditional = ca.Function.if_else("closed_or_solved", keep, solve)

    def closed(qa, guess):
        out = conditional(ready(qa, guess, Gam), qa, guess, Gam)
        oks.append(out[-1])
        return out[:-1]

    hs = h / substeps
    stage_ok = STAGE_TOLERANCE * max(1.0, mech.characteristic_length)
    qa, va, guess = Q_a, V_a, Qg
    for _ in range(substeps):
        # the substep's start from the warm start (the previous sample's q⁺:
        # already closed); the next start or the end from the substep's
        # prediction (after its Newton step)
        qa, va, guess, stage_res = _rk4_substep(
            lambda qs, vs: plant_fd_T(qs, vs, Tau, Pi, Arm, Fric, Gam),
            lambda *a: stage(*a, Gam), closed(qa, guess), qa, va, hs)
        oks.append(ca.if_else(stage_res <= stage_ok, 1, 0))
    q_end = closed(qa, guess)
    v_end = vres(q_end, va, Gam)
    res_max = _max_abs(plant.phi(q_end, Gam))
    if nominal and n_g:                         # a γ this variant does not model: not converged
        oks.append(ca.if_else(ca.mmax(ca.fabs(Gam)) == 0, 1, 0))
    ok = oks[0]
    for o in oks[1:]:
        ok = ca.fmin(ok, o)
    chk = ca.sum1(qa) + ca.sum1(va)
    ok = ca.if_else(chk == chk, ok, 0)         # NaN (singular H) counts as not converged
    raw = qa + Noise
    y = ca.if_else(Res > 0, Res * ca.floor(raw / ca.fmax(Res, 1e-300) + 0.5), raw)
    step = ca.Function("step", [Q_a, V_a, Qg, Tau, Pi, Arm, Fric, h, Noise, Res, Gam],
                       [qa, va, q_end, res_max, v_end, ok, y],
                       ["q_a", "dq_a", "q_guess", "tau_a", "pi", "armature", "friction", "h",
                        "noise", "resolution", "geometry"],
                       ["q_a_next", "dq_a_next", "q_next", "residual", "velocity_residual",
                        "converged", "y_next"])

    # -- fused controller-model query ---------------------------------------------
    ddq_m, arm_m = ca.MX.sym("ddq_a", n), ca.MX.sym("armature", n)
    qm, _, okm = funcs.closure(Q_a, Qg)
    Hm, Cm, Gm = funcs.hcg(qm, V_a)
    taum = funcs.inverse_dynamics(qm, V_a, ddq_m) + arm_m * ddq_m
    model_fun = ca.Function("model", [Q_a, V_a, ddq_m, Qg, arm_m],
                            [qm, okm, Hm + ca.diag(arm_m), Cm, Gm, taum],
                            ["q_a", "dq_a", "ddq_a", "q_guess", "armature"],
                            ["q", "converged", "H", "C", "G", "tau_a"])
    plant_closure = ca.Function("plant_closure", [Q_a, Qg, Gam], list(plant.closure(Q_a, Qg, Gam)),
                                ["q_a", "q_guess", "geometry"], ["q", "residual", "converged"])
    return StepFunctions(plant_fd, step, task, model_fun, plant_closure, plant_phi, plant_pose,
                         int(substeps))


def _stage_closure(mech, plant, n_g, nominal=False) -> ca.Function:
    """stage(q_prev, T, bias, d_qa, geometry) -> q: the closure at
    q_a,prev + Δq_a from the closed q_prev, predicted to second order,
    q̃ = q_prev ⊕ (T Δq_a + ½ bias) (``bias`` = c² Ṫ q̇_a for a Δq_a ≈ c q̇_a;
    T, Ṫ q̇_a at q_prev: ∂q/∂q_a = T, and along q̇_a the second derivative is
    Ṫ q̇_a), exact on the actuated coordinates, then
    :data:`STAGE_NEWTON_STEPS` Newton steps on the passive ones (SX);
    ``nominal``: built at γ = 0 (the input stays, unused)."""
    model = mech.model
    n, nq, nv = mech.n, model.nq, model.nv
    ip, rows = [int(i) for i in mech.idx_p], [int(r) for r in plant.rows]
    q0, T, bias = ca.SX.sym("q_prev", nq), ca.SX.sym("T", nv, n), ca.SX.sym("bias", nv)
    d, gam = ca.SX.sym("d_qa", n), ca.SX.sym("geometry", n_g)
    qs = lie.integrate(model, q0, ca.mtimes(T, d) + 0.5 * bias)
    g_k = ca.DM.zeros(n_g) if nominal else gam
    for _ in range(STAGE_NEWTON_STEPS if ip and rows else 0):
        qs = newton.newton_step(model, ip, plant.phi(qs, g_k)[rows], plant.K(qs, g_k)[rows, ip], qs)
    return ca.Function("stage_closure", [q0, T, bias, d, gam], [ca.cse(qs)],
                       ["q_prev", "T", "bias", "d_qa", "geometry"], ["q"])


def _structured_kernels(mech, plant, split, n_g, nominal=False):
    """The RK4 stages' kernels (forward dynamics, inner-stage closure,
    velocity residual) of the actuated step, computed through the
    loop-decoupling split q = (q_i, q_d) of :mod:`prr_dyn.model.coordinates`:
    the same ODE in the same coordinates as ``plant_fd_T`` and
    :func:`_stage_closure` (equal to round-off), with every solve on K_d,
    one small block per leg, and n × n solves with T_a = ∂q_a/∂q_i, instead
    of solves on the coupled K_p. With T_i, Ṫ_i of the split
    (:func:`~prr_dyn.symbolic.reduced.twist_shaping`), T_a = T_i[actuated],
    q̇_i = T_a⁻¹ q̇_a and b = Ṫ_i q̇_i (thesis ch. 2 in the coordinates q_i)::

        (T_iᵀ M T_i + T_aᵀ diag(armature) T_a) q̈_i
            = T_aᵀ (τ_a − f(q̇_a) − diag(armature) b_a) − T_iᵀ RNEA(q, T_i q̇_i, b)
        q̈_a = T_a q̈_i + b_a

    (the drive forces mapped by the virtual work of q̇_a = T_a q̇_i). The
    kernels pass [T_i; T_a] and b where the actuated kernels pass T and
    Ṫ q̇_a = b − T_i T_a⁻¹ b_a: the stage's prediction q_prev ⊕ (T Δq_a + ½ c² Ṫ q̇_a)
    is q_prev + T_i T_a⁻¹ (Δq_a − ½ c² b_a) + ½ c² b. Its Newton step at
    fixed q_a (K Δq = −Φ, Δq_a = 0): w = K_d⁻¹ Φ on the dependent
    coordinates (zero on q_i), Δq = T_i T_a⁻¹ w_a − w. ``nominal``: built at
    γ = 0 (the input stays, unused)."""
    model = mech.model
    nv, n, nq = model.nv, mech.n, model.nq
    ii, dd = [int(i) for i in split.independent], [int(i) for i in split.dependent]
    ia, rows = [int(i) for i in mech.idx_a], [int(r) for r in plant.rows]
    tf = tree.tree_functions(model, geometry=not nominal)
    q = ca.SX.sym("q", nq)
    dq_a, tau = ca.SX.sym("dq_a", n), ca.SX.sym("tau_a", n)
    pi, arm = ca.SX.sym("pi", tree.N_PI * (model.njoints - 1)), ca.SX.sym("armature", n)
    fric, gam = ca.SX.sym("friction", len(FRICTION_FIELDS) * n), ca.SX.sym("geometry", n_g)
    g_k = ca.DM.zeros(n_g) if nominal else gam            # nominal: γ folds out
    gj = None if nominal else modelled(gam, geometry_layout(mech).active)[:6 * (model.njoints - 1)]

    Kr = plant.K(q, g_k)[rows, :]
    dq_i = ca.SX.sym("dq_i", n)
    Ti, Tdi = reduced.twist_shaping(model, q, Kr, dq_i, ii, dd)
    Ta = Ti[ia, :]
    vi = ca.solve(Ta, dq_a)
    b = ca.substitute(ca.mtimes(Tdi, dq_i), dq_i, vi)
    M = tf.M(q, pi) if nominal else tf.M(q, pi, gj)
    H = ca.mtimes(Ti.T, ca.mtimes(M, Ti))
    H = ca.triu(H) + ca.triu(H, False).T + ca.mtimes(Ta.T, ca.mtimes(ca.diag(arm), Ta))
    bias = ca.mtimes(Ti.T, tree.rnea(model, q, ca.mtimes(Ti, vi), b, pi, geometry=gj))
    # the armature's force diag(armature) q̈_a = diag(armature) (T_a q̈_i + b_a)
    drive = tau - drive_friction_force(dq_a, fric) - arm * b[ia]
    ddq_i = ca.solve(H, ca.mtimes(Ta.T, drive) - bias)
    ddq_a = ca.mtimes(Ta, ddq_i) + b[ia]
    fd = ca.Function("structured_fd", [q, dq_a, tau, pi, arm, fric, gam],
                     [ca.densify(x) for x in ca.cse([ddq_a, ca.vertcat(Ti, Ta), b, _max_abs(plant.phi(q, g_k))])])
    vres = ca.Function("structured_velocity_residual", [q, dq_a, gam],
                       [ca.mmax(ca.fabs(ca.mtimes(Kr, ca.mtimes(Ti, vi))))])

    q0, P, bs = ca.SX.sym("q_prev", nq), ca.SX.sym("T", nv + n, n), ca.SX.sym("bias", nv)
    d = ca.SX.sym("d_qa", n)
    qs = q0 + ca.mtimes(P[:nv, :], ca.solve(P[nv:, :], d - 0.5 * bs[ia])) + 0.5 * bs
    for _ in range(STAGE_NEWTON_STEPS):
        Kq = plant.K(qs, g_k)[rows, :]
        Tq, _ = reduced.twist_shaping(model, qs, Kq, None, ii, dd)
        w = ca.SX.zeros(nv)
        wd = newton.solve(Kq[:, dd], plant.phi(qs, g_k)[rows])
        for k, i in enumerate(dd):
            w[i] = wd[k]
        qs = qs + ca.mtimes(Tq, ca.solve(Tq[ia, :], w[ia])) - w
    stage = ca.Function("structured_stage", [q0, P, bs, d, gam], [ca.densify(ca.cse(qs))],
                        ["q_prev", "T", "bias", "d_qa", "geometry"], ["q"])
    return fd, stage, vres


def _rk4_substep(fd, stage, q1, qa, va, h):
    """One classical RK4 step of length h (s) of d/dt (q_a, q̇_a) = (q̇_a, plant_fd)
    from the closed configuration q1 at q_a (Φ(q1) = 0) -> q_a⁺, q̇_a⁺,
    q_pred, stage_residual. ``fd(q, q̇_a)`` -> (q̈_a, T, Ṫ q̇_a, max |Φ(q)|),
    ``stage(q_prev, T, bias, Δq_a)`` the inner stages' closure
    (:func:`_stage_closure`). Stages 2 and 4 move Δq_a = (h/2) q̇_a,s−1 +
    O(h²) and take the second-order term (h/2)² Ṫ q̇_a of the previous
    stage (its forward dynamics' bias); stage 3 and the end move Δq_a =
    O(h²) and take the first-order one: O((h|q̇_a|)³) off, then a Newton
    step. ``q_pred`` is the end's, the warm start of the end's convergent
    solve (its first check passes); ``stage_residual`` = max |Φ| (m) of the
    three inner stages."""
    k1v, T1, A1, _ = fd(q1, va)
    qa2, va2 = qa + 0.5 * h * va, va + 0.5 * h * k1v
    q2 = stage(q1, T1, (0.5 * h) ** 2 * A1, qa2 - qa)
    k2v, T2, A2, r2 = fd(q2, va2)
    qa3, va3 = qa + 0.5 * h * va2, va + 0.5 * h * k2v
    q3 = stage(q2, T2, 0 * A2, qa3 - qa2)                      # Δq_a = h²/4 q̈_a,1
    k3v, T3, A3, r3 = fd(q3, va3)
    qa4, va4 = qa + h * va3, va + h * k3v
    q4 = stage(q3, T3, (0.5 * h) ** 2 * A3, qa4 - qa3)
    k4v, T4, A4, r4 = fd(q4, va4)
    qa_next = qa + h / 6 * (va + 2 * va2 + 2 * va3 + va4)
    va_next = va + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    q_pred = stage(q4, T4, 0 * A4, qa_next - qa4)              # Δq_a = O(h²)
    return qa_next, va_next, q_pred, ca.fmax(ca.fmax(r2, r3), r4)


def _max_abs(x):
    """max |x| (0 for an empty x, a mechanism without loops)."""
    return ca.mmax(ca.fabs(x)) if x.shape[0] else ca.DM(0)


def _pose(mech, q, geometry=None):
    """Task pose of ``mech.task_frame`` at q (SX): with ``geometry`` (γ) that
    of the perturbed joint placements (:func:`prr_dyn.model.kinematics.pose_coordinates`)."""
    model = mech.model
    oMi = reduced.joint_placements(model, q, geometry)
    R, p = reduced.frame_placement(model, oMi, mech.task_frame)
    return ca.vertcat(*pose_coordinates(mech, R, p, atan2=ca.atan2, log3=reduced.log3,
                                        mtimes=lambda a, b: ca.mtimes(a, ca.DM(b))))


def load_step(mech, funcs: reduced.ReducedFunctions | None = None, *,
              substeps: int = DEFAULT_SUBSTEPS, cache=None, flags=None, geometry: bool = True) -> Compiled:
    """Compile (once, cached; :func:`prr_dyn.symbolic.build.load_library`,
    the path of :func:`prr_dyn.symbolic.export.load_compiled`) and load the
    step functions (attribute access: ``s.step``, ``s.task``, ``s.plant_fd``,
    ``s.model``); the VM with a warning if no compiler works. With a warm
    cache nothing is derived and ``symbolic`` is None. ``geometry``: the
    variant of ``step`` (:func:`step_functions`; False: a plant without
    calibration errors, ``lib.geometry`` says which)."""
    _check_substeps(substeps)
    built = []

    def build_functions():
        built.append(step_functions(mech, funcs, substeps=substeps, geometry=geometry))
        return built[0].functions()

    prefix = f"{c_prefix(mech)}_step{int(substeps)}{'' if geometry else 'n'}"
    lib = build.load_library(mech, build_functions, prefix, f"{prefix}_sim", names=STEP_NAMES,
                             cache=cache, flags=flags,
                             what="the simulator's step" + ("" if geometry else " (nominal geometry)"))
    lib.symbolic = built[0] if built else None
    lib.substeps = int(substeps)
    lib.geometry = bool(geometry)
    return lib


def symbolic_step(lib: Compiled, mech, funcs: reduced.ReducedFunctions | None = None) -> StepFunctions:
    """The :class:`StepFunctions` a :func:`load_step` library was built from,
    derived now (once) if the library came from a warm cache (the compiled
    closed loop and the compiled laws are built from them)."""
    if lib.symbolic is None:
        lib.symbolic = step_functions(mech, funcs, substeps=lib.substeps, geometry=lib.geometry)
    return lib.symbolic
