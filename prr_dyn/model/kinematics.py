"""Generic task-space kinematics of a closed chain, from the constrained model.

The task pose is the placement of ``mech.task_frame`` reduced to
``mech.task_coordinates``: positions x, y, z (m) and planar angles rx, ry,
rz (rad) about the fixed world axes (valid for planar motion, where the
frame only rotates about that axis). The task Jacobian maps actuated
velocities onto task velocities, J_x = S J_frame T (LOCAL_WORLD_ALIGNED),
the inverse of the thesis's J_p (4.7) for a non-redundant mechanism.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from prr_dyn.model.closure import SINGULARITY_THRESHOLD
from prr_dyn.errors import SingularConfiguration
from prr_dyn.model.state import State



def planar_angle(R, axis: str, atan2=np.arctan2):
    """Rotation angle (rad) of R about world axis ``axis`` ("rx", "ry", "rz").

    ``atan2`` selects the back end (``casadi.atan2`` for symbolic R), so the
    numeric and the symbolic task pose share this one definition."""
    if axis == "rz":
        return atan2(R[1, 0], R[0, 0])
    if axis == "ry":
        return atan2(R[0, 2], R[2, 2])
    return atan2(R[2, 1], R[1, 1])


def task_pose(state: State) -> np.ndarray:
    """Forward kinematics: the task pose (m, rad) at a consistent state."""
    mech = state.mechanism
    pin.framesForwardKinematics(mech.model, mech.data, state.q)
    M = mech.data.oMf[mech.task_frame]
    return np.array([M.translation["xyz".index(c)] if c in "xyz" else float(planar_angle(M.rotation, c))
                     for c in mech.task_coordinates])


def task_jacobian(state: State) -> np.ndarray:
    """J_x = ∂x/∂q_a (task rows × n): J_frame (LOCAL_WORLD_ALIGNED) · T."""
    mech = state.mechanism
    pin.computeJointJacobians(mech.model, mech.data, state.q)
    pin.updateFramePlacements(mech.model, mech.data)
    J = pin.getFrameJacobian(mech.model, mech.data, mech.task_frame, pin.LOCAL_WORLD_ALIGNED)
    return J[mech.task_rows] @ state.T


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
    s = np.linalg.svd(rows[:, None] * J * cols[None, :], compute_uv=False)
    return float(s[-1] / s[0]) if s[0] > 0 else 0.0


def check_task_regular(state: State) -> float:
    """:func:`task_singularity`, raising :class:`SingularConfiguration` below
    :data:`prr_dyn.model.closure.SINGULARITY_THRESHOLD` (a type-I singularity:
    some task direction cannot be moved)."""
    mu = task_singularity(state)
    if not mu >= SINGULARITY_THRESHOLD:
        raise SingularConfiguration(f"{state.mechanism.name}: task Jacobian singular at "
                                    f"q_a={state.q_a} (homogenized inverse condition {mu:.2e})")
    return mu
