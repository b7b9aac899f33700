"""Building the Pinocchio objects of a mechanism from its :class:`Description`.

* :func:`build_tree`: the spanning tree as a ``pin.Model`` (Pinocchio's URDF
  parser), with the YAML ``joint_type`` changes applied (SPHERICAL: a
  ``JointModelSpherical``, nq = 4, nv = 3, integrated on SO(3);
  UJOINT_<ab>: two revolutes about axes a then b of the joint frame, named
  ``<joint>_<a>`` and ``<joint>_<b>``; FIXED: frozen at 0) and unbounded
  position limits where the ``<limit>`` gives none;
* :func:`add_loop_frames`: one operational frame per loop anchor, placed on
  any Pinocchio frame (link, joint or fixed-joint frame);
* :func:`constraint_models`: the closures as Pinocchio constraint models;
* :func:`freeze`: a tree with some joints locked at a configuration
  (``pin.buildReducedModel``; frames keep their names and placements).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from prr_dyn.errors import LoopDefinitionError, ModelFileError

_AXES = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}


@dataclass(frozen=True)
class LoopFrames:
    """A loop closure as two operational frames of the ``pin.Model``."""
    name: str
    kind: str          # "point" or "frame"
    pred_frame: int
    succ_frame: int


def build_tree(description, name: str):
    """The tree of ``description`` as a ``pin.Model`` (see module docstring)
    and the revolute triples merged into ball joints (:func:`revolute_balls`)."""
    try:
        model = pin.buildModelFromXML(description.urdf_xml)
    except (RuntimeError, ValueError) as exc:
        raise ModelFileError(f"{description.source}: Pinocchio cannot build the tree: {exc}") from None
    for joint in description.unbounded_joints:
        if model.existJointName(joint):
            j = model.getJointId(joint)
            sl = slice(model.idx_qs[j], model.idx_qs[j] + model.nqs[j])
            model.lowerPositionLimit[sl] = -np.inf
            model.upperPositionLimit[sl] = np.inf
    changes = dict(description.joint_types)
    if changes:
        model = _retype_joints(model, changes, name)
        fixed = [model.getJointId(j) for j, kind in changes.items() if kind == "FIXED"]
        if fixed:
            model = freeze(model, fixed, pin.neutral(model))
    keep = set(description.actuated) | {description.task_frame} | {
        a.frame for lp in description.loops for a in (lp.predecessor, lp.successor)}
    balls = revolute_balls(model, keep)
    return (merge_revolute_balls(model, balls) if balls else model), \
        [tuple(model.names[j] for j in ball) for ball in balls]


def _retype_joints(model: pin.Model, changes: dict, name: str) -> pin.Model:
    """Copy of ``model`` with the joints of ``changes`` re-typed
    (SPHERICAL, UJOINT_<ab>; FIXED joints are copied and frozen later)."""
    replace = {}
    for joint, kind in changes.items():
        if kind == "FIXED":
            continue
        j = model.getJointId(joint)
        if model.nvs[j] != 1:
            raise ModelFileError(f"{name}: joint_type {kind} of joint {joint!r}: only a 1-DoF "
                                 f"joint can be re-typed (it has nv = {model.nvs[j]})")
        placement = model.jointPlacements[j]
        if kind == "SPHERICAL":
            replace[j] = [(pin.JointModelSpherical(), placement, joint)]
        else:
            a, b = kind[-2], kind[-1]
            replace[j] = [(_AXES[a](), placement, f"{joint}_{a}"),
                          (_AXES[b](), pin.SE3.Identity(), f"{joint}_{b}")]
    return rebuild(model, replace)


def rebuild(model: pin.Model, replace: dict, absorbed: dict | None = None,
            parent_of: dict | None = None) -> pin.Model:
    """Copy of ``model`` in which joint j of ``replace`` becomes the chain
    ``replace[j]`` = [(joint model, placement, name), ...] (the last one
    carries j's body and frames; a chain of several joints gets one JOINT
    frame per new joint, and j's own JOINT frame is dropped). Joints of
    ``absorbed`` (old id → old id of the joint replacing it) are not
    created: their massless bodies vanish, their JOINT frames are dropped."""
    absorbed = absorbed or {}
    new = pin.Model()
    new.name = model.name
    new.gravity = model.gravity
    new_id = {0: 0}          # old joint id -> id of the new joint carrying its body
    for j in range(1, model.njoints):
        if j in absorbed:
            continue
        parent = new_id[(parent_of or {}).get(j, model.parents[j])]
        if j in replace:
            for joint_model, placement, joint_name in replace[j]:
                parent = new.addJoint(parent, joint_model, placement, joint_name)
                if len(replace[j]) > 1:
                    new.addFrame(pin.Frame(joint_name, parent, pin.SE3.Identity(),
                                           pin.FrameType.JOINT), False)
            jid = parent
        else:
            sl, sv = _q_slice(model, j), slice(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])
            jid = new.addJoint(parent, model.joints[j], model.jointPlacements[j], model.names[j],
                               model.effortLimit[sv], model.velocityLimit[sv],
                               model.lowerPositionLimit[sl], model.upperPositionLimit[sl])
            new.armature[new.idx_vs[jid]: new.idx_vs[jid] + new.nvs[jid]] = model.armature[sv]
        new.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
        new_id[j] = jid
        for old, target in absorbed.items():
            if target == j:
                new_id[old] = jid
    dropped = {model.names[j] for j, chain in replace.items() if len(chain) > 1}
    dropped |= {model.names[j] for j in absorbed}
    dropped |= {f.name for f in model.frames if f.parentJoint in absorbed and f.type == pin.FrameType.BODY}
    for k in range(1, len(model.frames)):
        f = model.frames[k]
        if f.type in (pin.FrameType.JOINT, pin.FrameType.BODY) and f.name in dropped \
                and (f.type == pin.FrameType.BODY) == (f.parentJoint in absorbed):
            continue            # replaced by one frame per new joint
        new.addFrame(pin.Frame(f.name, new_id[f.parentJoint], f.placement, f.type, f.inertia), False)
    return new


def _children(model: pin.Model, j: int) -> list[int]:
    return [k for k in range(j + 1, model.njoints) if model.parents[k] == j]


def _is_massless(model: pin.Model, j: int) -> bool:
    inertia = model.inertias[j]
    return inertia.mass == 0 and not np.any(inertia.inertia)


def revolute_balls(model: pin.Model, keep: set[str]) -> list[tuple[int, int, int]]:
    """Chains of three revolute joints a → b → c (each the only child of the
    previous, the links of a and b massless, no frame on them but their
    joint and link frames) with concurrent origins and independent axes at
    the neutral configuration: a ball joint written as three revolutes.
    Joints and frames named in ``keep`` are never part of one."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    on_joint = {}
    for f in model.frames:
        if f.type not in (pin.FrameType.JOINT, pin.FrameType.BODY) or f.name in keep:
            on_joint.setdefault(f.parentJoint, []).append(f.name)
    out, used = [], set()
    for a in range(1, model.njoints):
        chain = [a]
        while len(chain) < 3:
            kids = _children(model, chain[-1])
            if len(kids) != 1:
                break
            chain.append(kids[0])
        if len(chain) < 3 or used & set(chain):
            continue
        if any(model.names[j] in keep or model.nvs[j] != 1 or model.nqs[j] != 1
               or not model.joints[j].shortname().startswith("JointModelR") for j in chain):
            continue
        if not (_is_massless(model, chain[0]) and _is_massless(model, chain[1])) \
                or on_joint.get(chain[0]) or on_joint.get(chain[1]):
            continue
        axes, points = [], []
        for j in chain:
            axis = joint_axis(model.joints[j])
            axes.append(data.oMi[j].rotation @ axis)
            points.append(data.oMi[j].translation)
        scale = max(1.0, max(np.linalg.norm(p) for p in points))
        if max(np.linalg.norm(p - points[0]) for p in points) > 1e-9 * scale:
            continue
        if abs(np.linalg.det(np.array(axes))) < 1e-3:
            continue
        out.append(tuple(chain))
        used |= set(chain)
    return out


def joint_axis(joint) -> np.ndarray:
    """The unit axis of a revolute or prismatic joint.

    Parameters
    ----------
    joint : pin.JointModel
        RX/RY/RZ, their unbounded forms, PX/PY/PZ, or an unaligned
        revolute or prismatic joint.

    Returns
    -------
    np.ndarray
        (3,) the axis in the joint frame.
    """
    short = joint.shortname()
    if short in ("JointModelRX", "JointModelRUBX", "JointModelPX"):
        return np.array([1.0, 0, 0])
    if short in ("JointModelRY", "JointModelRUBY", "JointModelPY"):
        return np.array([0, 1.0, 0])
    if short in ("JointModelRZ", "JointModelRUBZ", "JointModelPZ"):
        return np.array([0, 0, 1.0])
    return np.asarray(joint.extract().axis, float).ravel()


def merge_revolute_balls(model: pin.Model, balls) -> pin.Model:
    """Each ball a → b → c of :func:`revolute_balls` becomes one Pinocchio
    spherical joint named after c, placed where c's frame is at the neutral
    configuration (no gimbal singularity: SO(3) is integrated directly)."""
    replace, absorbed = {}, {}
    for a, b, c in balls:
        placement = model.jointPlacements[a] * model.jointPlacements[b] * model.jointPlacements[c]
        replace[c] = [(pin.JointModelSpherical(), placement, model.names[c])]
        absorbed[a], absorbed[b] = c, c
    return _rebuild_merged(model, replace, absorbed)


def _rebuild_merged(model, replace, absorbed):
    """:func:`rebuild` where a replaced joint's parent is its absorbed chain's root's parent."""
    roots = {}
    for old, target in absorbed.items():
        roots.setdefault(target, []).append(old)
    fixed_parent = {c: model.parents[min(chain)] for c, chain in roots.items()}
    return rebuild(model, replace, absorbed, fixed_parent)


def _q_slice(model: pin.Model, j: int) -> slice:
    return slice(model.idx_qs[j], model.idx_qs[j] + model.nqs[j])


def freeze(model: pin.Model, joint_ids, q: np.ndarray) -> pin.Model:
    """``model`` with the joints ``joint_ids`` locked at their values in q."""
    return pin.buildReducedModel(model, sorted(int(j) for j in joint_ids), q)


def restrict_configuration(model: pin.Model, reduced: pin.Model, q: np.ndarray) -> np.ndarray:
    """The configuration of ``reduced`` (a tree of ``model`` with joints
    frozen or replaced) that agrees with ``q`` on the joints it keeps
    unchanged; replaced joints are at their neutral value."""
    out = pin.neutral(reduced)
    for j in range(1, reduced.njoints):
        if model.existJointName(reduced.names[j]):
            old = model.getJointId(reduced.names[j])
            if model.joints[old].shortname() == reduced.joints[j].shortname():
                out[_q_slice(reduced, j)] = q[_q_slice(model, old)]
    return out


def lock_spherical(model: pin.Model, q: np.ndarray, joint_id: int, omega: np.ndarray):
    """Chain replacing the spherical joint ``joint_id``: a universal joint
    made of two revolutes (``<name>_u1`` with a massless link, then
    ``<name>``) whose axes are orthogonal to ``omega`` (the joint's relative
    angular velocity in an idle motion, child frame): the idle spin is
    removed, the two other rotations kept. The joint's rotation at q goes
    into the placement, so the chain at 0 is the spherical joint at q, and
    its singularity (first angle ±π/2) is a quarter turn away."""
    R = pin.Quaternion(q[_q_slice(model, joint_id)]).normalized().toRotationMatrix()
    w = omega / np.linalg.norm(omega)
    a1 = np.cross(w, np.eye(3)[int(np.argmin(np.abs(w)))])
    a1 /= np.linalg.norm(a1)
    a2 = np.cross(w, a1)
    name = model.names[joint_id]
    placement = model.jointPlacements[joint_id] * pin.SE3(R, np.zeros(3))
    return [(pin.JointModelRevoluteUnaligned(a1), placement, f"{name}_u1"),
            (pin.JointModelRevoluteUnaligned(a2), pin.SE3.Identity(), name)]
def frame_id(model: pin.Model, name: str, what: str, mechanism: str) -> int:
    """Id of the Pinocchio frame ``name``, the link's (BODY) frame when a
    joint has the same name (URDF names links and joints separately);
    :class:`LoopDefinitionError` naming ``what`` refers to it if there is none."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        raise LoopDefinitionError(f"{mechanism}: {what} names unknown frame {name!r} (no link, "
                                  "joint or fixed-joint frame of that name)")
    bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    return (bodies or ids)[0]


def add_loop_frames(model: pin.Model, loops, mechanism: str) -> tuple[LoopFrames, ...]:
    """Add the two anchor frames of each loop closure to ``model``
    (``loop__<name>__pred`` / ``__succ``), or find them if already there."""
    out = []
    for loop in loops:
        ids = []
        for role, anchor in (("pred", loop.predecessor), ("succ", loop.successor)):
            frame_name = f"loop__{loop.name}__{role}"
            if model.existFrame(frame_name):
                ids.append(model.getFrameId(frame_name))
                continue
            base = model.frames[frame_id(model, anchor.frame, f"loop {loop.name!r}", mechanism)]
            placement = base.placement * pin.SE3(anchor.rotation, anchor.translation)
            frame = pin.Frame(frame_name, base.parentJoint, placement, pin.FrameType.OP_FRAME)
            ids.append(model.addFrame(frame, False))
        if model.frames[ids[0]].parentJoint == model.frames[ids[1]].parentJoint:
            raise LoopDefinitionError(f"{mechanism}: loop {loop.name!r} joins two frames of the "
                                      "same body: it closes no loop")
        out.append(LoopFrames(loop.name, loop.kind, ids[0], ids[1]))
    return tuple(out)


def constraint_models(model: pin.Model, loop_frames):
    """The closures as ``PointAnchorConstraintModel`` / ``FrameAnchorConstraintModel``
    and as legacy ``RigidConstraintModel`` (CONTACT_3D / 6D, LOCAL), the form
    ``pin.constraintDynamics`` takes."""
    cms, rcms = [], pin.StdVec_RigidConstraintModel()
    for lf in loop_frames:
        f1, f2 = model.frames[lf.pred_frame], model.frames[lf.succ_frame]
        args = (model, f1.parentJoint, f1.placement, f2.parentJoint, f2.placement)
        if lf.kind == "point":
            cms.append(pin.PointAnchorConstraintModel(*args))
            contact = pin.ContactType.CONTACT_3D
        else:
            cms.append(pin.FrameAnchorConstraintModel(*args))
            contact = pin.ContactType.CONTACT_6D
        rcm = pin.RigidConstraintModel(contact, *args, pin.LOCAL)
        rcm.name = lf.name
        rcms.append(rcm)
    return cms, rcms


def body_name(model: pin.Model, j: int) -> str:
    """The link that joint ``j`` moves (its first BODY frame), else the joint's name."""
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == j:
            return f.name
    return model.names[j]
