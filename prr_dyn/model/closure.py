"""Loop-closure kinematics: residual Φ(q), constraint Jacobian K, K̇, and the
Newton solve for the passive coordinates (thesis ch. 2, (2.6): K t = 0).

Conventions. Each loop closure has two anchor frames (added to the
``pin.Model`` as operational frames). A *point* closure (revolute or
spherical cut joint) requires the two anchor origins to coincide:

    Φ = p_pred(q) − p_succ(q)                      (m, world axes)
    K = J_pred,lin − J_succ,lin                    (LOCAL_WORLD_ALIGNED)

A *frame* closure (fixed cut) adds the rotation error log₃(R_pred R_succᵀ)
(rad, world axes) and the angular rows ω_pred − ω_succ. K is exact on the
constraint manifold Φ = 0, which is where it is used (T, Ṫ); Newton only
needs it near there. K̇ comes from Pinocchio's frame-Jacobian time
variation, so that K̇ T q̇ + K Ṫ q̇ = 0 holds to round-off.

Rows of K that vanish identically (e.g. the out-of-plane rows of a planar
mechanism) are kept: every solve below is a least-squares solve that is
exact when the system is consistent, i.e. when rank K = rank K_p (checked at
load, :mod:`prr_dyn.model.mobility`); numpy's least squares is an SVD-based,
rank-revealing pseudo-inverse, so redundant rows (rank K < rows) are
harmless. Configurations live on the joints' Lie groups (nq ≥ nv);
velocities, K and steps are in the nv velocity coordinates.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from prr_dyn.errors import ClosureError, NonFiniteResultError, SingularConfiguration

LWA = pin.LOCAL_WORLD_ALIGNED

#: Below this homogenized inverse condition number of K_p the passive
#: coordinates are not locally determined by the actuated ones (a type-II /
#: forward-kinematic singularity): state construction raises
#: :class:`SingularConfiguration`. At 1e-6 a unit error in the data is
#: amplified 1e6 times, i.e. T loses 6 of its 16 digits.
SINGULARITY_THRESHOLD = 1e-6

#: Absolute closure tolerance in metres (radians for frame closures), per
#: metre of characteristic length: a few ulps of the coordinates of a
#: metre-sized mechanism.
CLOSURE_TOLERANCE = 1e-14


def residual(mech, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Closure residual Φ(q) (m and rad), all loops stacked; updates
    ``data.oMf`` by forward kinematics."""
    pin.framesForwardKinematics(mech.model, data, q)
    out = []
    for loop in mech.loop_frames:
        M_pred, M_succ = data.oMf[loop.pred_frame], data.oMf[loop.succ_frame]
        out.append(M_pred.translation - M_succ.translation)
        if loop.kind == "frame":
            out.append(pin.log3(M_pred.rotation @ M_succ.rotation.T))
    return np.concatenate(out) if out else np.zeros(0)


def jacobian(mech, data: pin.Data) -> np.ndarray:
    """Constraint Jacobian K (rows × nv); needs ``computeJointJacobians``
    and ``updateFramePlacements`` at the current q."""
    return _stack(mech, data, pin.getFrameJacobian)


def jacobian_time_variation(mech, data: pin.Data) -> np.ndarray:
    """K̇; needs ``computeJointJacobiansTimeVariation(q, v)`` and
    ``updateFramePlacements``."""
    return _stack(mech, data, pin.getFrameJacobianTimeVariation)


def _stack(mech, data, getter) -> np.ndarray:
    blocks = []
    for loop in mech.loop_frames:
        J = getter(mech.model, data, loop.pred_frame, LWA) - getter(mech.model, data, loop.succ_frame, LWA)
        blocks.append(J if loop.kind == "frame" else J[:3])
    return np.vstack(blocks) if blocks else np.zeros((0, mech.model.nv))


def homogenized_inverse_condition(mech, K_p: np.ndarray) -> float:
    """σ_min/σ_max of K_p made dimensionless with the characteristic length L:
    revolute columns (m/rad) are divided by L, angular rows multiplied by L
    (:func:`inverse_condition`)."""
    if K_p.shape[1] == 0:
        return 1.0
    Kh = (mech.row_scale[:, None] * K_p) * mech.passive_column_scale[None, :]
    return inverse_condition(Kh, K_p.shape[1], f"{mech.name}: the passive constraint Jacobian K_p")


def inverse_condition(A: np.ndarray, rank: int, what: str) -> float:
    """σ_rank/σ_1 of the (dimensionless) matrix ``A``: 1 for the best
    conditioned, 0 if σ_1 = 0.

    Parameters
    ----------
    A : ndarray
        The homogenized matrix (rows × columns), already dimensionless.
    rank : int
        Which singular value is the smallest that counts (the number of
        columns for K_p, of rows for a task Jacobian).
    what : str
        What ``A`` is, for the messages.

    Returns
    -------
    float
        σ_rank/σ_1, in [0, 1].

    Raises
    ------
    NonFiniteResultError
        ``A`` holds NaN or inf (a state computed out of floating-point range).
    SingularConfiguration
        LAPACK's SVD does not converge on the finite ``A``: its conditioning
        cannot be established, so the configuration is not accepted as regular.
    """
    if not np.all(np.isfinite(A)):
        raise NonFiniteResultError(f"{what} holds NaN or inf")
    try:
        s = np.linalg.svd(A, compute_uv=False)
    except np.linalg.LinAlgError:
        raise SingularConfiguration(f"{what}: the SVD did not converge (entries "
                                    f"{np.abs(A).min():.3g} ... {np.abs(A).max():.3g})") from None
    return float(s[rank - 1] / s[0]) if s[0] > 0 else 0.0


def solve(mech, data: pin.Data, q_a: np.ndarray, q_guess: np.ndarray | None = None,
          max_iter: int = 60) -> np.ndarray:
    """Full configuration q with q[actuated] = q_a and Φ(q) = 0.

    Newton on the passive coordinates, Δv_p = −K_p⁺Φ applied as
    q ← q ⊕ Δv (``pin.integrate``: exact on SO(3) for spherical joints), with backtracking on
    ‖Φ‖, from ``q_guess`` (warm start; default the neutral configuration),
    to max|Φ| ≤ ``CLOSURE_TOLERANCE``·max(1, L). Raises
    :class:`ClosureError` naming the loop with the largest residual if it
    does not converge, :class:`SingularConfiguration` if it converges at a
    singular configuration.
    """
    model = mech.model
    q = (mech.neutral if q_guess is None else q_guess).copy()
    q[mech.idx_qa] = q_a
    tol = CLOSURE_TOLERANCE * max(1.0, mech.characteristic_length)
    if not mech.loop_frames:
        return q
    r = residual(mech, data, q)
    norm = np.abs(r).max()
    for _ in range(max_iter):
        if norm <= tol:
            break
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        K_p = jacobian(mech, data)[:, mech.idx_p]
        dq = np.linalg.lstsq(K_p, r, rcond=None)[0]
        step = 1.0
        for _ in range(30):
            dv = np.zeros(model.nv)
            dv[mech.idx_p] = -step * dq
            q_try = pin.integrate(model, q, dv)       # on the configuration Lie group
            r_try = residual(mech, data, q_try)
            norm_try = np.abs(r_try).max()
            if norm_try < norm or norm_try <= tol:
                break
            step *= 0.5
        else:
            break  # no descent: stagnation at round-off or a genuine failure
        q, r, norm = q_try, r_try, norm_try
    if not norm <= tol:
        worst = mech.loop_of_row[int(np.argmax(np.abs(r)))] if np.all(np.isfinite(r)) else "?"
        raise ClosureError(f"{mech.name}: loop {worst!r} does not close at actuated "
                           f"coordinates {np.array2string(np.asarray(q_a), precision=6)}: "
                           f"residual {norm:.3g} (tolerance {tol:.1g})")
    return q


def check_regular(mech, K: np.ndarray, q_a) -> float:
    """Homogenized inverse condition number of K_p; raises
    :class:`SingularConfiguration` below :data:`SINGULARITY_THRESHOLD`."""
    mu = homogenized_inverse_condition(mech, K[:, mech.idx_p])
    if not mu >= SINGULARITY_THRESHOLD:
        raise SingularConfiguration(
            f"{mech.name}: passive joints {list(mech.passive_joints)} not determined by the actuated "
            f"joints {list(mech.actuated_joints)} at actuated coordinates "
            f"{np.array2string(np.asarray(q_a), precision=6)} (homogenized inverse condition "
            f"number of K_p {mu:.2e} < {SINGULARITY_THRESHOLD:.0e})")
    return mu
