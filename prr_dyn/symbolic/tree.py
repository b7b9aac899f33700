"""CasADi transcription of the tree dynamics of a ``pin.Model``.

``pinocchio.casadi`` is not in the PyPI wheel (Pinocchio issue #2759), so
this module re-states the recursive Newton-Euler algorithm (RNEA) on CasADi
symbols, driven by the model's own data: ``model.parents``,
``model.jointPlacements``, each joint's motion subspace, ``model.inertias``
(through the inertial parameter vector pi), ``model.armature`` and
``model.gravity``. Everything else follows by differentiation:

    tau = M(q) a + C(q, v) v + g(q) = Y(q, v, a) pi + diag(armature) a
    M   = d tau / d a          (joint-space inertia matrix, with armature)
    g   = tau(q, 0, 0)         (generalized gravity)
    C   = Christoffel-symbol Coriolis matrix of M, so dM/dt = C + C^T
    Y   = d tau / d pi         (joint torque regressor, without armature)

Conventions are Pinocchio's (spatial_v2 with the linear part first): a
motion is (v, w) [m/s, rad/s], a force is (f, n) [N, N m], both expressed in
the joint frame; ``model.jointPlacements[i]`` is the placement of joint i in
the frame of its parent joint at q = 0 and ``model.inertias[i]`` is body i's
inertia in joint i's frame. SI units throughout.

Inertial parameters, 10 per joint (body) i = 1 .. njoints-1, in the order of
``pin.Inertia.toDynamicParameters()`` (checked against pin 4.1):

    pi_i = [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]

[kg, kg m, kg m^2], where c is the centre of mass and I the rotational
inertia about the joint frame *origin* (not about c). tau is linear in pi.

Supported joints: revolute about x/y/z (``JointModelRX`` ...), revolute
about an arbitrary axis (``JointModelRevoluteUnaligned``), prismatic along
x/y/z and along an arbitrary axis, and the spherical joint
(``JointModelSpherical``: q a unit quaternion (x, y, z, w), nq = 4, v the
angular velocity in the child frame, nv = 3, motion subspace S = [0; I],
no bias; :mod:`prr_dyn.symbolic.lie`). q has nq entries, v, a and tau nv.
Anything else, including the unbounded revolutes (nq = 2 != nv = 1),
raises :class:`UnsupportedJointError`.

The Coriolis matrix: Pinocchio's ``computeCoriolisMatrix`` (pin 4.1) was
measured equal to the Christoffel-symbol C (to round-off, on UR5, Panda and
a mixed prismatic/revolute model; see tests/test_symbolic_tree.py), so C is
built here from the Christoffel symbols of M, in the closed form

    C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) v_k
    C    = 1/2 (Mdot + J - J^T),   Mdot = (dM/dq) v,  J = d(M v)/dq |_v

which makes C + C^T = Mdot hold symbolically. M v is taken as RNEA(q, 0, v)
without gravity (O(n)), not as M times v: that halves C's instruction count.
With ball joints the derivatives are tangent ones and C gets the so(3)
term 1/2 (M W + W M - blockdiag(p^)) (:mod:`prr_dyn.symbolic.lie`; equal
to Pinocchio's, tests/test_spherical_symbolic.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from prr_dyn.errors import InputValueError, UnsupportedJointError

from . import lie
from .se3 import perturb, se3

__all__ = ["TreeFunctions", "joint_axes", "joint_motion", "joint_placement", "pi0", "rnea",
           "tree_functions"]

N_PI = 10  # inertial parameters per body

_ALIGNED = {
    "JointModelRX": ("R", (1.0, 0.0, 0.0)),
    "JointModelRY": ("R", (0.0, 1.0, 0.0)),
    "JointModelRZ": ("R", (0.0, 0.0, 1.0)),
    "JointModelPX": ("P", (1.0, 0.0, 0.0)),
    "JointModelPY": ("P", (0.0, 1.0, 0.0)),
    "JointModelPZ": ("P", (0.0, 0.0, 1.0)),
}
_UNALIGNED = {
    "JointModelRevoluteUnaligned": "R",
    "JointModelPrismaticUnaligned": "P",
}


# --------------------------------------------------------------------------
# model data
# --------------------------------------------------------------------------

def joint_axes(model: pin.Model) -> list[tuple[str, np.ndarray]]:
    """Kind ('R' revolute, 'P' prismatic, 'S' spherical) and unit axis
    (None for 'S') of joints 1 .. n-1.

    The axis is expressed in the joint frame. Raises UnsupportedJointError
    for any other joint type, and for nq != nv except the spherical joint.
    """
    out = []
    for i in range(1, model.njoints):
        joint = model.joints[i]
        name = joint.shortname()
        label = f"joint {model.names[i]!r} (index {i}, {name})"
        if name == "JointModelSpherical":
            out.append(("S", None))
            continue
        if joint.nq != joint.nv:
            raise UnsupportedJointError(
                f"{label}: nq = {joint.nq} != nv = {joint.nv}; the symbolic "
                "tree handles nq != nv for spherical joints only (use a bounded "
                "revolute instead of an unbounded one)")
        if name in _ALIGNED:
            kind, axis = _ALIGNED[name]
            out.append((kind, np.array(axis)))
        elif name in _UNALIGNED:
            axis = np.asarray(joint.extract().axis, dtype=float).reshape(3)
            if abs(np.linalg.norm(axis) - 1.0) > 1e-9:
                # Pinocchio uses the axis as given and assumes it is unit
                raise UnsupportedJointError(
                    f"{label}: axis {axis} is not a unit vector")
            out.append((_UNALIGNED[name], axis))
        else:
            raise UnsupportedJointError(
                f"{label}: unsupported joint type; the symbolic tree handles "
                "revolute and prismatic joints (aligned or unaligned) and "
                "spherical joints (JointModelSpherical) only")
    return out


def pi0(model: pin.Model) -> np.ndarray:
    """The model's own inertial parameters pi, shape (10 (njoints-1),).

    Concatenation of ``model.inertias[i].toDynamicParameters()`` for
    i = 1 .. njoints-1 [kg, kg m, kg m^2].
    """
    return np.concatenate([model.inertias[i].toDynamicParameters()
                           for i in range(1, model.njoints)])


# --------------------------------------------------------------------------
# spatial algebra on 3-vectors (casadi SX / MX / DM)
# --------------------------------------------------------------------------

def _rot(axis: np.ndarray, qi):
    """Joint rotation R_J(qi) for a revolute about the unit ``axis``."""
    c, s = ca.cos(qi), ca.sin(qi)
    if np.count_nonzero(axis) == 1:          # about x, y or z: no round-off
        k = int(np.flatnonzero(axis)[0])
        ss = float(axis[k]) * s
        i, j = (k + 1) % 3, (k + 2) % 3
        R = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]
        R[k][k] = 1
        R[i][i], R[i][j] = c, -ss
        R[j][i], R[j][j] = ss, c
        return ca.vertcat(*[ca.horzcat(*row) for row in R])
    K = ca.DM(pin.skew(axis))                # Rodrigues
    return ca.DM.eye(3) + s * K + (1 - c) * ca.mtimes(K, K)


def joint_motion(kind: str, axis, qi):
    """Joint transform X_J = (R, p) at its configuration ``qi`` (1 entry, or
    the quaternion of a spherical joint) and its motion subspace, a list of
    columns (linear, angular) in the joint frame (one per velocity entry)."""
    zero = ca.DM.zeros(3)
    if kind == "S":
        return (lie.quaternion_rotation(qi), zero), [(zero, ca.DM(e)) for e in np.eye(3)]
    e = ca.DM(axis)
    if kind == "R":
        return (_rot(axis, qi[0]), zero), [(zero, e)]
    return (ca.DM.eye(3), qi[0] * e), [(e, zero)]


def _act_inv_motion(R, p, v, w):
    """M^-1 . (v, w) for M = (R, p): (R^T (v - p x w), R^T w)."""
    return ca.mtimes(R.T, v - ca.cross(p, w)), ca.mtimes(R.T, w)


def _act_force(R, p, f, n):
    """M . (f, n) for M = (R, p): (R f, R n + p x R f)."""
    Rf = ca.mtimes(R, f)
    return Rf, ca.mtimes(R, n) + ca.cross(p, Rf)


def _cross_motion(v1, w1, v2, w2):
    """(v1, w1) x (v2, w2) = (w1 x v2 + v1 x w2, w1 x w2)."""
    return ca.cross(w1, v2) + ca.cross(v1, w2), ca.cross(w1, w2)


def _cross_force(v, w, f, n):
    """(v, w) x* (f, n) = (w x f, w x n + v x f)."""
    return ca.cross(w, f), ca.cross(w, n) + ca.cross(v, f)


def _inertia_times(pi_i, v, w):
    """Spatial inertia from its 10 parameters, applied to the motion (v, w).

    With m, h = m c and I_O (about the frame origin):
    I (v, w) = (m v - h x w, h x v + I_O w) [N s, N m s].
    """
    m, h = pi_i[0], pi_i[1:4]
    I_O = ca.vertcat(ca.horzcat(pi_i[4], pi_i[5], pi_i[7]),
                     ca.horzcat(pi_i[5], pi_i[6], pi_i[8]),
                     ca.horzcat(pi_i[7], pi_i[8], pi_i[9]))
    return m * v - ca.cross(h, w), ca.cross(h, v) + ca.mtimes(I_O, w)


# --------------------------------------------------------------------------
# algorithms
# --------------------------------------------------------------------------

def _column(x, n: int, what: str):
    """x as an n x 1 casadi column (numbers become DM, checked finite)."""
    if isinstance(x, (ca.SX, ca.MX, ca.DM)):
        if x.numel() != n or min(x.shape) > 1:
            raise InputValueError(f"{what}: expected {n} entries, got shape "
                                  f"{x.shape}")
        if isinstance(x, ca.DM) and not np.all(np.isfinite(np.array(x))):
            raise InputValueError(f"{what}: holds NaN or inf")
        return ca.reshape(x, n, 1)
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputValueError(f"{what}: not a numeric array ({exc})") from None
    if arr.size != n or (arr.ndim > 1 and sorted(arr.shape)[-2] != 1):
        raise InputValueError(f"{what}: expected {n} entries, got shape "
                              f"{arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputValueError(f"{what}: holds NaN or inf")
    return ca.DM(arr.reshape(n, 1))


def _gravity(model: pin.Model, gravity):
    """Spatial gravity (g_lin, g_ang) [m/s^2, rad/s^2] as two 3-columns."""
    if gravity is None:
        gravity = model.gravity
    if isinstance(gravity, pin.Motion):
        gravity = gravity.vector
    if isinstance(gravity, (ca.SX, ca.MX, ca.DM)):
        n = gravity.numel()
    else:
        n = np.asarray(gravity, dtype=float).size
    if n not in (3, 6):
        raise InputValueError(f"gravity: expected 3 (linear) or 6 (spatial, "
                              f"linear first) entries, got {n}")
    g = _column(gravity, n, "gravity")
    return (g, ca.DM.zeros(3)) if n == 3 else (g[0:3], g[3:6])


def joint_placement(model: pin.Model, i: int, geometry=None):
    """Placement (R, p) of joint i in its parent's frame, ``model.jointPlacements[i]``,
    times the calibration error δM_i = (exp₃(δθ), δp) of γ's entries
    6(i−1) .. 6i−1 if ``geometry`` (casadi) is given (:mod:`prr_dyn.model.geometry`)."""
    M = se3(model.jointPlacements[i])
    return M if geometry is None else perturb(M, geometry[6 * (i - 1):6 * i])


def rnea(model: pin.Model, q, v, a, pi, gravity=None, geometry=None):
    """Inverse dynamics tau = RNEA(q, v, a; pi) on casadi symbols.

    q [rad | m | unit quaternion] shape (nq,), v [rad/s | m/s], a
    [rad/s^2 | m/s^2] shape (nv,) each; pi: inertial parameters, shape
    (10 (njoints-1),), see the module docstring; gravity: None for
    ``model.gravity``, else the linear gravity (3,) or the spatial gravity
    (6,, linear first) [m/s^2], numeric or symbolic. Returns tau [N m | N],
    an nv x 1 casadi expression (SX, MX, or DM for numeric inputs), equal to
    ``pin.rnea`` including the armature term diag(model.armature) a.
    ``geometry``: None, or the joints' calibration errors γ (casadi, 6 per
    joint, :func:`joint_placement`): the RNEA of the model with every
    joint placement M_i replaced by M_i · δM_i.

    Forward pass (i = 1 .. n-1, lambda = parent, X = liMi = placement * joint):
        v_i = X^-1 v_lambda + S_i qd_i
        a_i = X^-1 a_lambda + S_i qdd_i + v_i x S_i qd_i,  a_0 = -gravity
        f_i = I_i a_i + v_i x* I_i v_i
    Backward pass (i = n-1 .. 1):
        tau_i = S_i^T f_i + armature_i qdd_i,   f_lambda += X f_i
    """
    axes = joint_axes(model)
    n = model.nv
    q = _column(q, model.nq, "q")
    v = _column(v, n, "v")
    a = _column(a, n, "a")
    pi = _column(pi, N_PI * (model.njoints - 1), "pi")
    g_lin, g_ang = _gravity(model, gravity)
    if geometry is not None:
        geometry = _column(geometry, 6 * (model.njoints - 1), "geometry")

    nj = model.njoints
    X, S = [None] * nj, [None] * nj               # X_i = [(R0, p0), (RJ, pJ)]
    vel = [(ca.DM.zeros(3), ca.DM.zeros(3))] + [None] * (nj - 1)
    acc = [(-g_lin, -g_ang)] + [None] * (nj - 1)
    f = [None] * nj
    for i in range(1, nj):
        kind, axis = axes[i - 1]
        k, kq = model.joints[i].idx_v, model.joints[i].idx_q
        XJ, S[i] = joint_motion(kind, axis, q[kq:kq + model.nqs[i]])
        X[i] = [joint_placement(model, i, geometry), XJ]
        lam = model.parents[i]
        vp, wp = vel[lam]
        ap, alp = acc[lam]
        for R, p in X[i]:                         # (A B)^-1 x = B^-1 A^-1 x
            vp, wp = _act_inv_motion(R, p, vp, wp)
            ap, alp = _act_inv_motion(R, p, ap, alp)
        vJ = _subspace_times(S[i], v[k:k + len(S[i])])
        vel[i] = (vp + vJ[0], wp + vJ[1])
        cv, cw = _cross_motion(*vel[i], *vJ)
        aJ = _subspace_times(S[i], a[k:k + len(S[i])])
        acc[i] = (ap + aJ[0] + cv, alp + aJ[1] + cw)
        pi_i = pi[N_PI * (i - 1):N_PI * i]
        Ia = _inertia_times(pi_i, *acc[i])
        vxIv = _cross_force(*vel[i], *_inertia_times(pi_i, *vel[i]))
        f[i] = (Ia[0] + vxIv[0], Ia[1] + vxIv[1])

    tau = [None] * n
    for i in range(nj - 1, 0, -1):
        k = model.joints[i].idx_v
        fi, ni = f[i]
        for c, (s_lin, s_ang) in enumerate(S[i]):
            tau[k + c] = (ca.dot(s_lin, fi) + ca.dot(s_ang, ni)
                          + float(model.armature[k + c]) * a[k + c])
        lam = model.parents[i]
        if lam > 0:
            for R, p in reversed(X[i]):           # (A B) f = A (B f)
                fi, ni = _act_force(R, p, fi, ni)
            f[lam] = (f[lam][0] + fi, f[lam][1] + ni)
    return ca.vertcat(*tau)


def _subspace_times(S, x):
    """S x for the motion-subspace columns S and joint velocities x."""
    lin, ang = S[0][0] * x[0], S[0][1] * x[0]
    for c in range(1, len(S)):
        lin, ang = lin + S[c][0] * x[c], ang + S[c][1] * x[c]
    return lin, ang


@dataclass(frozen=True)
class TreeFunctions:
    """Named casadi Functions of one model's tree dynamics (SI units).

    rnea(q, v, a, pi) -> tau   inverse dynamics [N m | N]
    M(q, pi) -> M              joint-space inertia (with armature), symmetric
    C(q, v, pi) -> C           Christoffel Coriolis matrix, Mdot = C + C^T
    g(q, pi) -> g              generalized gravity [N m | N]
    Y(q, v, a) -> Y            regressor d tau / d pi, tau = Y pi + armature a
    pi0                        the model's own pi (numpy, see :func:`pi0`)

    Built with ``geometry=True`` each Function takes the joints' calibration
    errors γ (6 (njoints − 1),) as its last input ``geometry``.
    """

    rnea: ca.Function
    M: ca.Function
    C: ca.Function
    g: ca.Function
    Y: ca.Function
    pi0: np.ndarray


def tree_functions(model: pin.Model, geometry: bool = False) -> TreeFunctions:
    """Build the named casadi Functions rnea, M, C, g, Y of ``model`` (SX).

    M = d tau/d a of RNEA with v = 0 and no gravity, symmetrized exactly by
    mirroring its upper triangle; g = RNEA(q, 0, 0); C from the Christoffel
    symbols of M (module docstring); Y = d tau/d pi (independent of pi).
    ``geometry``: also take the joints' calibration errors (last input).
    """
    n, n_pi = model.nv, N_PI * (model.njoints - 1)
    q, v, a = ca.SX.sym("q", model.nq), ca.SX.sym("v", n), ca.SX.sym("a", n)
    pi = ca.SX.sym("pi", n_pi)
    gam = ca.SX.sym("geometry", 6 * (model.njoints - 1)) if geometry else None
    zero_n = ca.DM.zeros(n)

    tau = rnea(model, q, v, a, pi, geometry=gam)
    Ma = rnea(model, q, zero_n, a, pi, gravity=ca.DM.zeros(3), geometry=gam)
    J = ca.jacobian(Ma, a)
    M = ca.triu(J) + ca.triu(J, False).T
    g = rnea(model, q, zero_n, zero_n, pi, geometry=gam)
    Mdot = lie.rate(model, M, q, v)               # (dM/dq) v
    Mv = rnea(model, q, zero_n, v, pi, gravity=ca.DM.zeros(3), geometry=gam)   # = M v
    Jv = lie.tangent_jacobian(model, Mv, q)       # O(n^2), not of M's graph
    C = 0.5 * (Mdot + Jv - Jv.T)
    if lie.balls(model):       # so(3) structure constants, of the bodies' inertia only
        W = lie.skew_blocks(model, v)           # (the armature is a diagonal, as in pin.rnea)
        Mb = M - ca.diag(ca.DM(model.armature)) if np.any(model.armature) else M
        Mbv = Mv - ca.DM(model.armature) * v if np.any(model.armature) else Mv
        C = C + 0.5 * (ca.mtimes(Mb, W) + ca.mtimes(W, Mb) - lie.skew_blocks(model, Mbv))
    Y = ca.jacobian(tau, pi)

    def fun(name, ins, outs):
        ins = ins + [("geometry", gam)] if geometry else ins
        return ca.Function(name, [x for _, x in ins], [ca.cse(y) for _, y in outs],
                           [k for k, _ in ins], [k for k, _ in outs])

    return TreeFunctions(
        rnea=fun("rnea", [("q", q), ("v", v), ("a", a), ("pi", pi)],
                 [("tau", tau)]),
        M=fun("M", [("q", q), ("pi", pi)], [("M", M)]),
        C=fun("C", [("q", q), ("v", v), ("pi", pi)], [("C", C)]),
        g=fun("g", [("q", q), ("pi", pi)], [("g", g)]),
        Y=fun("Y", [("q", q), ("v", v), ("a", a)], [("Y", Y)]),
        pi0=pi0(model),
    )
