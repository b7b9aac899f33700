"""Independent coordinates that decouple the loops: the chain to the body
where all loops meet.

The reduced dynamics of thesis ch. 2 holds in any set of n independent
coordinates, not only the actuated ones: with the split q = (q_i, q_d) the
twist-shaping matrix is T_i = ∂q/∂q_i = [I; −K_d⁺ K_i] and H_i = T_iᵀ M T_i,
exactly as (2.8) with the actuated split. The split pays when many loops
meet at one body (a platform) and each loop closes a separate branch (a
leg): if q_i are the joints of the tree path from the root to that body,
every loop's residual depends on q_i and on its own branch only, so K_d is
block-diagonal, one small block per loop, and the closure at given q_i is
one small independent solve per leg instead of one coupled solve over all
passive joints (the direct kinematics that actuated coordinates need).

:func:`independent_coordinates` finds such a split from the topology and
checks it numerically at the reference configuration; it returns None, with
the reason, where there is none (the Delta: its chain to the platform has
six joints for three degrees of freedom; ball joints; a chain whose
coordinates do not determine the loops). Nothing here knows which mechanism
it holds.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from prr_dyn.model import closure

__all__ = ["IndependentCoordinates", "independent_coordinates", "CONDITION_LIMIT"]

#: Largest condition number of K_d (columns scaled by the characteristic
#: length, as the closure solve's) and of T_a = ∂q_a/∂q_i at the reference
#: configuration for the split to be used: far from a singularity of the
#: chain (a gimbal lock of its wrist) or of the actuation. 1e6 leaves six
#: digits of a double; the built-in platforms measure 10-200.
CONDITION_LIMIT = 1e6


@dataclass(frozen=True)
class IndependentCoordinates:
    """A split q = (q_i, q_d) of the velocity coordinates (nq = nv).

    ``independent`` (n,) and ``dependent`` (nv − n,): velocity indices;
    ``body``: the joint whose body all loops meet; ``blocks``: the dependent
    indices grouped by the loops they close (each block solved on its own);
    ``condition``: cond(K_d) and cond(T_a) at the reference configuration."""
    independent: np.ndarray
    dependent: np.ndarray
    body: str
    blocks: tuple
    condition: tuple


def _meeting_joint(mech) -> int | None:
    """The joint whose body every loop touches (one side of each loop), if any."""
    model = mech.model
    sides = [{model.frames[lf.pred_frame].parentJoint, model.frames[lf.succ_frame].parentJoint}
             for lf in mech.loop_frames]
    common = set.intersection(*sides) if sides else set()
    common.discard(0)
    return min(common) if len(common) == 1 else None


def independent_coordinates(mech) -> tuple[IndependentCoordinates | None, str]:
    """The loop-decoupling split of ``mech`` and "" , or (None, reason).

    Conditions: no ball joint (nq = nv); every loop has one side on one
    body B; the tree path root → B has exactly n = mech.n velocity
    coordinates and differs from the actuated ones; K_d (the kept closure rows
    in the other coordinates) is square, of full rank and conditioned below
    :data:`CONDITION_LIMIT` at the reference configuration, and so is
    T_a = ∂q_a/∂q_i (the actuated coordinates follow from q_i and back)."""
    model = mech.model
    if model.nq != model.nv:
        return None, "ball joints (nq != nv)"
    if len(mech.loop_frames) < 2:
        return None, "fewer than two loops: nothing to decouple"
    body = _meeting_joint(mech)
    if body is None:
        return None, "the loops do not all meet at one body"
    chain = [int(model.idx_vs[j]) + k for j in model.supports[body] if j > 0
             for k in range(model.nvs[j])]
    if len(chain) != mech.n:
        return None, (f"the chain to {model.names[body]!r} has {len(chain)} coordinates "
                      f"for {mech.n} degrees of freedom")
    if sorted(chain) == sorted(int(i) for i in mech.idx_a):
        return None, "the chain's coordinates are the actuated ones"
    dependent = [j for j in range(model.nv) if j not in chain]
    data = model.createData()
    q = mech.neutral
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    K = closure.jacobian(mech, data)
    rows = np.flatnonzero(np.abs(K).max(axis=1) > 1e-12 * max(np.abs(K).max(), 1e-300))
    Kd = K[np.ix_(rows, dependent)] * np.where(mech.revolute_v[dependent], 1.0 / mech.characteristic_length, 1.0)
    if Kd.size == 0 or Kd.shape[0] != Kd.shape[1]:
        return None, f"{Kd.shape[0]} closure rows for {Kd.shape[1]} dependent coordinates"
    sv = np.linalg.svd(Kd, compute_uv=False)
    cond_d = sv[0] / sv[-1] if sv[-1] > 0 else np.inf
    if not cond_d < CONDITION_LIMIT:
        return None, f"K_d is singular or ill-conditioned at the reference (cond {cond_d:.3g})"
    Td = -np.linalg.solve(K[np.ix_(rows, dependent)], K[np.ix_(rows, chain)])
    T = np.zeros((model.nv, mech.n))
    T[chain, np.arange(mech.n)] = 1.0
    T[dependent, :] = Td
    Ta = T[mech.idx_a, :]
    sa = np.linalg.svd(Ta, compute_uv=False)
    cond_a = sa[0] / sa[-1] if sa[-1] > 0 else np.inf
    if not cond_a < CONDITION_LIMIT:
        return None, f"the actuated coordinates do not determine the chain (cond T_a {cond_a:.3g})"
    # blocks: dependent coordinates coupled through a shared closure row
    Kb = np.abs(K[np.ix_(rows, dependent)]) > 0
    groups, seen = [], set()
    for c in range(len(dependent)):
        if c in seen:
            continue
        stack, group = [c], set()
        while stack:
            k = stack.pop()
            if k in group:
                continue
            group.add(k)
            for r in np.flatnonzero(Kb[:, k]):
                stack.extend(int(j) for j in np.flatnonzero(Kb[r]) if j not in group)
        seen |= group
        groups.append(tuple(dependent[k] for k in sorted(group)))
    return IndependentCoordinates(np.array(chain, int), np.array(dependent, int), model.names[body],
                                  tuple(groups), (float(cond_d), float(cond_a))), ""
