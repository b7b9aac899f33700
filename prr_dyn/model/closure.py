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

#: Round-off floor of Φ per joint of a loop's two chains, in units of the
#: machine epsilon (times max(1, L), like the tolerance): each joint's
#: placement composed into a frame adds a few ulps to its rotation (entries
#: O(1)) and to its position (≤ L-sized), so the residual of an angular row
#: cannot get below ~eps per joint, whatever q. Newton that stagnates (no
#: step lowers max|Φ|) below this floor has converged to round-off: measured
#: at most 7.3 eps per joint over 8 Newton iterations past convergence at 60
#: configurations of each of 7 collection models (the iso6d five-bar; 4.6 on
#: the Delta-like linkage, 10.3 there before wrapped_passive_angles, when its
#: 5-7 joints per loop stagnated at 1.0e-14 ... 1.8e-14 > CLOSURE_TOLERANCE);
#: 32 leaves a factor 4. A closure that has no
#: solution stagnates at the geometric mismatch, decades above.
ROUNDOFF_ULPS_PER_JOINT = 32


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
    to max|Φ| ≤ ``CLOSURE_TOLERANCE``·max(1, L), or to a stagnation (no
    step lowers max|Φ|) below the round-off floor of the worst loop
    (:func:`roundoff_floor`). Raises
    :class:`ClosureError` naming the loop with the largest residual if it
    does not converge, :class:`SingularConfiguration` if it converges at a
    singular configuration.
    """
    model = mech.model
    q = (mech.neutral if q_guess is None else q_guess).copy()
    q[mech.idx_qa] = q_a
    wrap, centre = wrapped_passive_angles(mech)
    q[wrap] = wrapped(q[wrap], centre)
    tol = CLOSURE_TOLERANCE * max(1.0, mech.characteristic_length)
    if not mech.loop_frames:
        return q
    r = residual(mech, data, q)
    norm = np.abs(r).max()
    stagnated = False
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
            stagnated = True  # no descent: stagnation at round-off or a genuine failure
            break
        q, r, norm = q_try, r_try, norm_try
        q[wrap] = wrapped(q[wrap], centre)            # the same configuration
    if not norm <= tol:
        worst = mech.loop_of_row[int(np.argmax(np.abs(r)))] if np.all(np.isfinite(r)) else "?"
        if stagnated and norm <= roundoff_floor(mech, worst):
            return q
        raise ClosureError(f"{mech.name}: loop {worst!r} does not close at actuated "
                           f"coordinates {np.array2string(np.asarray(q_a), precision=6)}: "
                           f"residual {norm:.3g} (tolerance {tol:.1g})")
    return q


def wrapped_passive_angles(mech) -> tuple[np.ndarray, np.ndarray]:
    """(q indices, centres c) of the passive revolute joints with one angle
    coordinate whose position limits span at most a turn (or are infinite;
    c = the middle of the limits, else 0), which :func:`solve` keeps in
    [c − π, c + π): an angle within its limits is never moved, and any other
    is moved by whole turns only, the same configuration. Newton's
    least-squares steps from a cold start wind such a joint up by whole
    turns (measured up to 1455 rad on the collection's Delta-like linkage),
    where its ulps (2e-13 rad) hold max|Φ| above CLOSURE_TOLERANCE. A
    joint whose limits span more than a turn is left alone."""
    model = mech.model
    passive = set(mech.idx_p.tolist())
    index, centre = [], []
    for j in range(1, model.njoints):
        i = model.idx_qs[j]
        if not (model.nqs[j] == 1 and model.nvs[j] == 1 and model.idx_vs[j] in passive
                and model.joints[j].shortname().startswith("JointModelR")):
            continue
        lo, hi = float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i])
        if _limited(lo) and _limited(hi):
            if hi - lo > 2 * np.pi:
                continue
            index.append(i)
            centre.append(0.5 * (lo + hi))
        elif not _limited(lo) and not _limited(hi):
            index.append(i)
            centre.append(0.0)
    return np.array(index, int), np.array(centre, float)


def _limited(bound: float) -> bool:
    """A position limit, not ±inf or ±DBL_MAX (what a URDF joint without
    limits can be given)."""
    return abs(bound) < 1e300


def wrapped(angles: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """``angles`` (rad) shifted by whole turns into [centre − π, centre + π)."""
    return angles - 2 * np.pi * np.floor((angles - centre + np.pi) / (2 * np.pi))


def roundoff_floor(mech, loop_name: str) -> float:
    """Largest max|Φ| (m, rad) that is round-off for loop ``loop_name``:
    ``ROUNDOFF_ULPS_PER_JOINT`` · eps · (joints from the root to its two
    frames) · max(1, L); ``0`` for an unknown loop ("?": a NaN residual)."""
    model = mech.model
    for lp in mech.loop_frames:
        if lp.name == loop_name:
            joints = sum(len(model.supports[model.frames[f].parentJoint]) - 1
                         for f in (lp.pred_frame, lp.succ_frame))
            return (ROUNDOFF_ULPS_PER_JOINT * float(np.finfo(float).eps) * joints
                    * max(1.0, mech.characteristic_length))
    return 0.0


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
