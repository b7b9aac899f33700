"""The configuration Lie group of a ``pin.Model`` on casadi symbols: nq ≠ nv.

A Pinocchio spherical joint (``JointModelSpherical``) has a unit quaternion
q_s = (x, y, z, w) as configuration (nq = 4) and the body-frame angular
velocity ω (rad/s, in the joint's child frame) as velocity (nv = 3), so
that q ⊕ δ = q_s ⊗ exp(δ) (right multiplication, ``pin.integrate``). Every
other supported joint is 1-DoF with q ⊕ δ = q + δ. Functions of q (nq) are
differentiated along the group: their *tangent* derivative is

    D f(q)[δ] = d/ds f(q ⊕ s δ)|₀ = ∂f/∂q · Q(q) δ,   q̇ = Q(q) v,

with Q(q) (nq × nv) the identity on 1-DoF joints and, on a ball joint,
Q_s = ½ [w I + û ; −uᵀ] (q̇_s = ½ q_s ⊗ (ω, 0), u = (x, y, z)).

With quasi-velocities the Christoffel-symbol Coriolis matrix gets the
structure constants of so(3) (Levi-Civita connection in the frame of the
body angular velocities, Koszul's formula): with W = blockdiag(ω̂_s) and
p = M v,

    C = ½ (Ṁ + J − Jᵀ) + ½ (M W + W M − blockdiag(p̂_s)),   J = D(M v)

so that Ṁ = C + Cᵀ and C v = Ṁ v − D(½ vᵀ M v) + ω_s × p_s (Hamel's
equations: Euler's gyroscopic term on every ball's block). It equals
Pinocchio's ``computeCoriolisMatrix`` (measured, tests/test_spherical_symbolic.py).
Without ball joints every function here reduces to the Euclidean one.
SI units (rad, rad/s).
"""
from __future__ import annotations

import casadi as ca
import pinocchio as pin

__all__ = ["balls", "quaternion_rotation", "quaternion_exp", "quaternion_product", "integrate",
           "velocity_map", "tangent_jacobian", "tangent_transpose_times", "rate", "cross_blocks",
           "skew_blocks"]

#: Below this θ² (rad²) exp uses its series: error < θ⁸/10⁷ ≈ 1e-31.
_SERIES = 1e-6


def balls(model: pin.Model) -> list[tuple[int, int]]:
    """(idx_q, idx_v) of the model's spherical joints."""
    return [(model.idx_qs[j], model.idx_vs[j]) for j in range(1, model.njoints)
            if model.joints[j].shortname() == "JointModelSpherical"]


def _hat(u):
    return ca.vertcat(ca.horzcat(0, -u[2], u[1]), ca.horzcat(u[2], 0, -u[0]),
                      ca.horzcat(-u[1], u[0], 0))


def quaternion_rotation(x):
    """Rotation matrix of the unit quaternion x = (x, y, z, w):
    R = I + 2 w û + 2 û² (Eigen's ``toRotationMatrix``, the same entries)."""
    u, w = x[0:3], x[3]
    K = _hat(u)
    return ca.DM.eye(3) + 2 * w * K + 2 * ca.mtimes(K, K)


def quaternion_exp(d):
    """exp of a rotation vector d (rad) as a unit quaternion
    (sin(θ/2)/θ · d, cos(θ/2)), θ = ‖d‖; below θ² = 1e-6 the series in θ²
    (no square root: finite derivatives at d = 0)."""
    t2 = ca.dot(d, d)
    t = ca.sqrt(t2 + 1e-300)
    small = t2 < _SERIES
    a = ca.if_else(small, 0.5 - t2 / 48 + t2 * t2 / 3840, ca.sin(0.5 * t) / t)
    c = ca.if_else(small, 1 - t2 / 8 + t2 * t2 / 384, ca.cos(0.5 * t))
    return ca.vertcat(a * d, c)


def quaternion_product(a, b):
    """a ⊗ b of quaternions (x, y, z, w)."""
    ua, wa, ub, wb = a[0:3], a[3], b[0:3], b[3]
    return ca.vertcat(wa * ub + wb * ua + ca.cross(ua, ub), wa * wb - ca.dot(ua, ub))


def integrate(model: pin.Model, q, dv):
    """q ⊕ dv (``pin.integrate``): q + dv on 1-DoF joints, q_s ⊗ exp(dv_s)
    renormalized on ball joints (casadi; q (nq,), dv (nv,))."""
    parts, iq, iv = [], 0, 0
    for s_q, s_v in balls(model):
        if s_q > iq:
            parts.append(q[iq:s_q] + dv[iv:s_v])
        r = quaternion_product(q[s_q:s_q + 4], quaternion_exp(dv[s_v:s_v + 3]))
        parts.append(r / ca.norm_2(r))
        iq, iv = s_q + 4, s_v + 3
    if iq < model.nq:
        parts.append(q[iq:] + dv[iv:])
    return ca.vertcat(*parts)


def velocity_map(model: pin.Model, q):
    """Q(q) (nq × nv), q̇ = Q(q) v (module docstring); sparse."""
    Q = ca.SX(model.nq, model.nv) if isinstance(q, ca.SX) else ca.MX(model.nq, model.nv)
    ball = dict(balls(model))
    for j in range(1, model.njoints):
        iq, iv = model.idx_qs[j], model.idx_vs[j]
        if iq in ball:
            u, w = q[iq:iq + 3], q[iq + 3]
            Q[iq:iq + 3, iv:iv + 3] = 0.5 * (w * ca.DM.eye(3) + _hat(u))
            Q[iq + 3, iv:iv + 3] = -0.5 * u.T
        elif model.nvs[j]:
            Q[iq, iv] = 1
    return Q


def tangent_jacobian(model: pin.Model, f, q):
    """D f = ∂f/∂q · Q(q) (rows × nv): ``ca.jacobian`` if nq = nv."""
    J = ca.jacobian(f, q)
    return J if model.nq == model.nv else ca.mtimes(J, velocity_map(model, q))


def tangent_transpose_times(model: pin.Model, f, q, w):
    """(D f)ᵀ w = Q(q)ᵀ (∂f/∂q)ᵀ w (reverse mode, O(cost of f))."""
    g = ca.jtimes(f, q, w, True)
    return g if model.nq == model.nv else ca.mtimes(velocity_map(model, q).T, g)


def rate(model: pin.Model, f, q, v):
    """ḟ = D f [v], the time derivative of f(q) along the velocity v (nv)."""
    return ca.jtimes(f, q, v if model.nq == model.nv else ca.mtimes(velocity_map(model, q), v))


def cross_blocks(model: pin.Model, a, b):
    """The nv-vector with a_s × b_s on every ball joint's block, 0 elsewhere."""
    out = ca.SX.zeros(model.nv) if isinstance(a, ca.SX) or isinstance(b, ca.SX) else ca.MX.zeros(model.nv)
    for _, iv in balls(model):
        out[iv:iv + 3] = ca.cross(a[iv:iv + 3], b[iv:iv + 3])
    return out


def skew_blocks(model: pin.Model, x):
    """blockdiag(x̂_s) (nv × nv) over the ball joints, 0 elsewhere."""
    out = ca.SX(model.nv, model.nv) if isinstance(x, ca.SX) else ca.MX(model.nv, model.nv)
    for _, iv in balls(model):
        out[iv:iv + 3, iv:iv + 3] = _hat(x[iv:iv + 3])
    return out
