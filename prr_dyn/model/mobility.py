"""Mobility at an assembled configuration: ranks of K = [K_a K_p], redundant
closure rows and idle motions (thesis ch. 2: the actuated coordinates must
be a set of independent generalized coordinates).

At the assembled reference configuration q_ref, with K homogenized (angular
rows × L, revolute columns / L) and ranks by SVD (:data:`RANK_TOLERANCE`):

* rank K < rows: redundant but consistent closure rows (a 6d loop on a
  planar linkage); accepted, every solve is a least-squares one;
* rank K > rank K_p: the loops restrict the actuated coordinates
  (over-constrained) → :class:`~prr_dyn.errors.MobilityError`;
* rank K_p < n_p: free passive motions with the actuated joints held. A
  direction of null(K_p) is an **idle motion** if it moves one body (about
  an axis) and leaves every other body and the task frame still: a coaxial
  revolute pair welded by a 6d loop, a rod spinning between two ball
  joints. Idle motions are found body by body (the subspace of null(K_p)
  in which every body but one is still), and locked by freezing 1-DoF
  passive joints chosen by a column-pivoted QR of the idle directions (the
  best-conditioned choice, so the frozen set removes exactly them). Any
  other free motion → :class:`~prr_dyn.errors.MobilityError`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from prr_dyn.errors import MobilityError
from prr_dyn.model import build, closure

#: Relative singular-value cut for ranks (K, K_p) and null spaces.
RANK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class IdleMotion:
    """A passive motion no motor drives: ``body`` turns about the axis
    through ``point`` (m, world) along ``axis`` (unit, world) at q_ref;
    ``locked_joint`` is the joint frozen (or, if ``universal``, the
    spherical joint made a universal joint) to remove it."""
    body: str
    axis: np.ndarray
    point: np.ndarray
    locked_joint: str
    universal: bool = False

    def __str__(self) -> str:
        a, p = np.round(self.axis, 3), np.round(self.point, 4)
        return (f"idle motion of body {self.body!r} about axis {a.tolist()} through "
                f"{p.tolist()} m: joint {self.locked_joint!r} "
                + ("made universal" if self.universal else "locked"))


def rank(A: np.ndarray) -> int:
    if A.size == 0:
        return 0
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > RANK_TOLERANCE * max(s[0], 1e-300)))


def homogenized_K(mech, q: np.ndarray) -> np.ndarray:
    """K at q with angular rows × L and revolute columns / L (metres)."""
    data = mech.data
    pin.computeJointJacobians(mech.model, data, q)
    pin.updateFramePlacements(mech.model, data)
    cols = np.where(mech.revolute_v, 1.0 / mech.characteristic_length, 1.0)
    return (mech.row_scale[:, None] * closure.jacobian(mech, data)) * cols[None, :]


def check_ranks(mech, q: np.ndarray) -> dict:
    """Ranks at q; :class:`MobilityError` if over-constrained. Returns
    rows, rank, rank_p, mobility (nv − rank K) and the null space of K_p
    (columns in passive velocity coordinates, unscaled)."""
    K = homogenized_K(mech, q)
    r, K_p = rank(K), K[:, mech.idx_p]
    r_p = rank(K_p)
    if r > r_p:
        raise MobilityError(
            f"{mech.name}: over-constrained: the loops impose {r} independent constraints but "
            f"only {r_p} act on the passive coordinates, so they restrict the actuated joints "
            f"{list(mech.actuated_joints)} (mobility {mech.model.nv - r} < {mech.n} actuated)")
    null = np.zeros((mech.n_p, 0))
    if r_p < mech.n_p:
        _, _, Vt = np.linalg.svd(K_p)
        null = Vt[r_p:].T * mech.passive_column_scale[:, None]
    return {"rows": K.shape[0], "rank": r, "rank_p": r_p, "mobility": mech.model.nv - r,
            "null": null}


def _body_twists(mech, q, null):
    """World twists (6 × k: linear at the world origin, angular × L; m/s)
    of every body and of the task frame per null-space coordinate."""
    model, data = mech.model, mech.data
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    D = np.zeros((model.nv, null.shape[1]))
    D[mech.idx_p] = null
    scale = np.r_[np.ones(3), np.full(3, mech.characteristic_length)][:, None]
    bodies = [scale * (pin.getJointJacobian(model, data, j, pin.WORLD) @ D)
              for j in range(1, model.njoints)]
    task = scale * (pin.getFrameJacobian(model, data, mech.task_frame, pin.LOCAL_WORLD_ALIGNED) @ D)
    return bodies, task


def rigid_groups(mech) -> list[list[int]]:
    """Bodies (joint ids) welded together, with the actuated joints held, by
    frame (6d) closures or by an actuated joint, as groups: such a group
    moves as one body."""
    model = mech.model
    parent = list(range(model.njoints))

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i
    for lf in mech.loop_frames:
        if lf.kind == "frame":
            a = root(mech.model.frames[lf.pred_frame].parentJoint)
            b = root(mech.model.frames[lf.succ_frame].parentJoint)
            parent[max(a, b)] = min(a, b)
    for joint in mech.actuated_joints:
        j = model.getJointId(joint)
        a, b = root(j), root(model.parents[j])
        parent[max(a, b)] = min(a, b)
    groups = {}
    for j in range(1, mech.model.njoints):
        groups.setdefault(root(j), []).append(j)
    return list(groups.values())


def idle_motions(mech, q: np.ndarray, null: np.ndarray, task_is_given: bool = True):
    """Idle motions in null(K_p) at q and the 1-DoF joints that lock them:
    (list of (body joint id, direction in passive coordinates, twist),
    list of joint ids). A body is a group of :func:`rigid_groups`; massless
    bodies (the links inside a ball made of three revolutes) are part of
    the joints, not bodies that must stay still; the task frame must stay
    still if the files name it. :class:`MobilityError` if a free motion is
    not idle."""
    if null.shape[1] == 0:
        return [], []
    model = mech.model
    bodies, task = _body_twists(mech, q, null)
    size = max(np.abs(np.vstack(bodies)).max(), 1e-300)
    tol = RANK_TOLERANCE * size
    massive = [model.inertias[j].mass > 0 or np.abs(model.inertias[j].inertia).max() > 0
               for j in range(model.njoints)]
    moves = [False] + [np.abs(A).max() > tol for A in bodies]     # per joint id; bodies still in
    found = []                                                     # every free motion are skipped
    for group in rigid_groups(mech):
        if not any(massive[j] and moves[j] for j in group):
            continue
        others = [bodies[i - 1] for i in range(1, model.njoints)
                  if i not in group and massive[i] and moves[i]]
        others += [task] if task_is_given else []
        stacked = np.vstack(others) if others else np.zeros((0, null.shape[1]))
        s, Vt = np.linalg.svd(stacked, full_matrices=stacked.shape[0] < stacked.shape[1])[1:]
        k = int(np.sum(s > tol))
        for c in Vt[k:]:
            twist = max((bodies[j - 1] @ c for j in group), key=lambda t: np.abs(t).max())
            if np.abs(twist).max() > tol:
                found.append((group[0], null @ c, twist))
    directions = np.array([d for _, d, _ in found]).T if found else np.zeros((mech.n_p, 0))
    dims = rank(directions / mech.passive_column_scale[:, None]) if found else 0
    if dims < null.shape[1]:
        moving = [model.names[b + 1] for b, A in enumerate(bodies) if np.abs(A).max() > tol]
        task_moves = np.abs(task).max() > tol
        raise MobilityError(
            f"{mech.name}: under-determined: the loops fix only {mech.n_p - null.shape[1]} of the "
            f"{mech.n_p} passive coordinates; the actuated joints {list(mech.actuated_joints)} "
            f"leave {null.shape[1]} degree(s) of freedom free, {null.shape[1] - dims} of them not "
            f"an idle motion of one body (moving: {moving}"
            f"{', and the task frame' if task_moves else ''})")
    return found, _locking_joints(mech, directions, dims)


def _locking_joints(mech, directions: np.ndarray, m: int) -> list[tuple[int, np.ndarray | None]]:
    """Joints whose locking removes the idle ``directions`` (columns, passive
    coordinates), chosen by a column-pivoted QR of directionsᵀ: a 1-DoF
    joint is frozen (entry (joint id, None)); a spherical joint picked once
    becomes a universal joint orthogonal to its relative angular velocity
    ω in the idle motion (entry (joint id, ω))."""
    model = mech.model
    joint_of = [j for j in (model.getJointId(n) for n in mech.passive_joints) for _ in range(model.nvs[j])]
    lockable = np.array([model.nvs[j] == 1 or model.joints[j].shortname() == "JointModelSpherical"
                         for j in joint_of])
    scaled = directions.T / mech.passive_column_scale[None, :] * lockable[None, :]
    Q, R, piv = scipy.linalg.qr(scaled, pivoting=True, mode="economic")
    if np.abs(R[m - 1, m - 1]) <= 1e-6 * np.abs(R[0, 0]):
        raise MobilityError(f"{mech.name}: idle motions found but no set of 1-DoF or spherical "
                            "passive joints locks them")
    out, seen = [], set()
    for col in piv[:m]:
        j = joint_of[col]
        if j in seen:
            raise MobilityError(f"{mech.name}: two idle motions meet at joint {model.names[j]!r}; "
                                "no lock removes both")
        seen.add(j)
        if model.nvs[j] == 1:
            out.append((j, None))
        else:
            start = list(mech.idx_p).index(model.idx_vs[j])
            d = directions[:, int(np.argmax(np.abs(scaled[:, col])))]
            out.append((j, d[start: start + 3]))
    return out


def _link_of(model, joint: int) -> str:
    """The name of the link a joint carries (its first BODY frame)."""
    return next((f.name for f in model.frames
                 if f.type == pin.FrameType.BODY and f.parentJoint == joint), model.names[joint])


def describe(mech, found, locked) -> list[IdleMotion]:
    """One :class:`IdleMotion` per locked joint, for the idle motion (of
    :func:`idle_motions`) in which that joint's coordinate moves most."""
    model, out, used = mech.model, [], set()
    for joint, _ in locked:
        col = list(mech.idx_p).index(model.idx_vs[joint])
        order = sorted(range(len(found)), key=lambda i: -abs(found[i][1][col]) / np.linalg.norm(found[i][1]))
        i = next((i for i in order if i not in used), order[0])
        used.add(i)
        body, _, twist = found[i]
        v, w = twist[:3], twist[3:] / mech.characteristic_length
        axis = w / max(np.linalg.norm(w), 1e-300)
        point = np.cross(w, v) / max(w @ w, 1e-300)
        out.append(IdleMotion(_link_of(model, body), axis, point, model.names[joint],
                              model.joints[joint].shortname() == "JointModelSpherical"))
    return out


def lock_idle_motions(mech, q: np.ndarray, task_is_given: bool):
    """Ranks at the assembled q (:func:`check_ranks`), the idle motions
    (:func:`idle_motions`) and the locked tree: (ranks, list of
    :class:`IdleMotion`, (reduced model, its q) or None if nothing is idle).
    1-DoF joints are frozen first, then ball joints become two revolutes
    (:func:`prr_dyn.model.build.lock_spherical`)."""
    ranks = check_ranks(mech, q)
    found, locked = idle_motions(mech, q, ranks["null"], task_is_given)
    if not locked:
        return ranks, [], None
    full, reduced, q_reduced = mech.model, mech.model, q
    frozen = [j for j, w in locked if w is None]
    if frozen:
        reduced = build.freeze(full, frozen, q)
        q_reduced = build.restrict_configuration(full, reduced, q)
    universal = {reduced.getJointId(full.names[j]): w for j, w in locked if w is not None}
    if universal:
        unlocked, q_unlocked = reduced, q_reduced
        reduced = build.rebuild(unlocked, {j: build.lock_spherical(unlocked, q_unlocked, j, w)
                                           for j, w in universal.items()})
        q_reduced = build.restrict_configuration(unlocked, reduced, q_unlocked)
    return ranks, describe(mech, found, locked), (reduced, q_reduced)
