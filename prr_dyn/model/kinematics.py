"""Generic task-space kinematics of a closed chain, from the constrained model.

The task pose is the placement (R, p) of ``mech.task_frame`` reduced to
``mech.task_coordinates``: positions x, y, z (m, world axes) and angles
(rad):

* **one angle** (planar tasks, e.g. the P-R-R's x y rz): the planar angle
  about that fixed world axis, :func:`planar_angle` (the frame only rotates
  about it), absolute, as the thesis's φ;
* **two or three angles** (spatial tasks, e.g. a Gough-Stewart platform's x
  y z rx ry rz): the components of the *rotation vector*
  r = log₃(R R₀ᵀ) (world axes; R₀ the task frame's orientation at the
  mechanism's neutral configuration), :func:`rotation_vector`. Chosen over
  XYZ Euler angles because it has no singularity for rotation angles below
  π (Euler angles have one at a pitch of ±90°), because ṙ = ω to first
  order at the reference (the task Jacobian is as well conditioned as the
  frame's angular-velocity Jacobian), because a straight line in r from
  R₀ is a rotation about one fixed axis, and because for a rotation about
  one world axis it is the planar angle about it (relative to R₀).

The orientation error of two poses with rotation vectors r_d, r is the
angle of the relative rotation, ‖log₃(exp(r_d) exp(r)ᵀ)‖ (rad; in deg
``max_orientation_error_deg`` of :mod:`prr_dyn.simulation.metrics`),
:func:`orientation_error`.

The task Jacobian maps actuated velocities onto task velocities, J_x =
S J_frame T (LOCAL_WORLD_ALIGNED; for the rotation vector the angular rows
go through the inverse right Jacobian of SO(3), ṙ = J_log(R R₀ᵀ)(R R₀ᵀ)ᵀ ω),
the inverse of the thesis's J_p (4.7) for a non-redundant mechanism.
"""
from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from prr_dyn.errors import SingularConfiguration
from prr_dyn.model.closure import SINGULARITY_THRESHOLD, inverse_condition
from prr_dyn.model.state import State

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from prr_dyn.model.mechanism import Mechanism


def planar_angle(R: Any, axis: str, atan2: Callable[[Any, Any], Any] = np.arctan2) -> Any:
    """Rotation angle (rad) of R about world axis ``axis`` ("rx", "ry", "rz").

    ``atan2`` selects the back end (``casadi.atan2`` for symbolic R), so the
    numeric and the symbolic task pose share this one definition."""
    if axis == "rz":
        return atan2(R[1, 0], R[0, 0])
    if axis == "ry":
        return atan2(R[0, 2], R[2, 2])
    return atan2(R[2, 1], R[1, 1])


def spatial_orientation(mech: Mechanism) -> bool:
    """Whether the task's angles are rotation-vector components (two or
    three angular coordinates) rather than one planar angle."""
    return sum(c.startswith("r") for c in mech.task_coordinates) >= 2


_R0: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def reference_rotation(mech: Mechanism) -> np.ndarray:
    """R₀: the task frame's orientation at the neutral configuration
    (computed once per mechanism; a read-only array)."""
    if mech not in _R0:
        data = mech.model.createData()
        pin.framesForwardKinematics(mech.model, data, mech.neutral)
        R0 = data.oMf[mech.task_frame].rotation.copy()
        R0.flags.writeable = False
        _R0[mech] = R0
    return _R0[mech]


def pose_coordinates(mech: Mechanism, R: Any, p: Any, R0: np.ndarray | None = None, *,
                     atan2: Callable[[Any, Any], Any] = np.arctan2, log3: Callable[[Any], Any] = pin.log3,
                     mtimes: Callable[[Any, Any], Any] = np.matmul) -> list[Any]:
    """The task coordinates of a placement (R, p) of the task frame (module
    docstring), a list of m entries. ``atan2``, ``log3`` and ``mtimes``
    select the back end (``casadi.atan2``,
    :func:`prr_dyn.symbolic.reduced.log3` and ``casadi.mtimes`` for a
    symbolic R), so that the numeric and the symbolic task pose share this
    one definition."""
    angles = None
    if spatial_orientation(mech):
        R0 = reference_rotation(mech) if R0 is None else R0
        r = log3(mtimes(R, R0.T))
        angles = {"rx": r[0], "ry": r[1], "rz": r[2]}
    return [p["xyz".index(c)] if c in "xyz" else
            (angles[c] if angles is not None else planar_angle(R, c, atan2=atan2))
            for c in mech.task_coordinates]


def orientation_error(r_desired: ArrayLike, r: ArrayLike) -> float:
    """Angle (rad) of the relative rotation exp(r_d) exp(r)ᵀ of two
    rotation vectors (3,)."""
    Rd, R = pin.exp3(np.asarray(r_desired, float)), pin.exp3(np.asarray(r, float))
    return float(np.linalg.norm(pin.log3(Rd @ R.T)))


def pose_jacobian(mech: Mechanism, data: pin.Data, R0: np.ndarray | None = None) -> np.ndarray:
    """∂x/∂q (task rows × nv) of the task coordinates at the configuration
    of ``data`` (``computeJointJacobians`` and ``updateFramePlacements``
    done): LOCAL_WORLD_ALIGNED frame Jacobian rows; rotation-vector rows
    J_log(R R₀ᵀ)(R R₀ᵀ)ᵀ J_ω (module docstring)."""
    J = pin.getFrameJacobian(mech.model, data, mech.task_frame, pin.LOCAL_WORLD_ALIGNED)
    if spatial_orientation(mech):
        R0 = reference_rotation(mech) if R0 is None else R0
        Rrel = data.oMf[mech.task_frame].rotation @ R0.T
        J = J.copy()
        J[3:] = pin.Jlog3(Rrel) @ Rrel.T @ J[3:]
    return J[mech.task_rows]


def task_pose(state: State) -> np.ndarray:
    """Forward kinematics: the task pose (m, rad) at a consistent state."""
    mech = state.mechanism
    pin.framesForwardKinematics(mech.model, mech.data, state.q)
    M = mech.data.oMf[mech.task_frame]
    return np.array([float(x) for x in pose_coordinates(mech, M.rotation, M.translation)])


def task_jacobian(state: State) -> np.ndarray:
    """J_x = ∂x/∂q_a (task rows × n): :func:`pose_jacobian` · T."""
    mech = state.mechanism
    pin.computeJointJacobians(mech.model, mech.data, state.q)
    pin.updateFramePlacements(mech.model, mech.data)
    return pose_jacobian(mech, mech.data) @ state.T


def task_singularity(state: State) -> float:
    """Homogenized inverse condition number of J_x (1 = isotropic, 0 = singular).

    Rotational task rows (rad) are multiplied by the characteristic length
    L and revolute actuated columns divided by L, so that all entries are
    dimensionless; σ_min/σ_max of the result.
    """
    mech = state.mechanism
    J = task_jacobian(state)
    L = mech.characteristic_length
    rows = np.array([L if c.startswith("r") else 1.0 for c in mech.task_coordinates])
    cols = np.where(mech.revolute_v[mech.idx_a], 1.0 / L, 1.0)
    return inverse_condition(rows[:, None] * J * cols[None, :], min(J.shape),
                             f"{mech.name}: the task Jacobian J_x")


def check_task_regular(state: State) -> float:
    """:func:`task_singularity`, raising :class:`SingularConfiguration` below
    :data:`prr_dyn.model.closure.SINGULARITY_THRESHOLD` (a type-I singularity:
    some task direction cannot be moved)."""
    mu = task_singularity(state)
    if not mu >= SINGULARITY_THRESHOLD:
        raise SingularConfiguration(f"{state.mechanism.name}: task Jacobian singular at "
                                    f"q_a={state.q_a} (homogenized inverse condition {mu:.2e})")
    return mu
