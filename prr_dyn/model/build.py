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


def build_tree(description, name: str) -> pin.Model:
    """The tree of ``description`` as a ``pin.Model`` (see module docstring)."""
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
    if not changes:
        return model
    model = _retype_joints(model, changes, name)
    fixed = [model.getJointId(j) for j, kind in changes.items() if kind == "FIXED"]
    if fixed:
        model = freeze(model, fixed, pin.neutral(model))
    return model


def _retype_joints(model: pin.Model, changes: dict, name: str) -> pin.Model:
    """Copy of ``model`` with the joints of ``changes`` re-typed
    (SPHERICAL, UJOINT_<ab>; FIXED joints are copied and frozen later)."""
    new = pin.Model()
    new.name = model.name
    new.gravity = model.gravity
    new_id = {0: 0}          # old joint id -> id of the new joint carrying its body
    for j in range(1, model.njoints):
        old = model.joints[j]
        kind = changes.get(model.names[j])
        parent, placement = new_id[model.parents[j]], model.jointPlacements[j]
        if kind is not None and kind != "FIXED" and old.nv != 1:
            raise ModelFileError(f"{name}: joint_type {kind} of joint {model.names[j]!r}: only a "
                                 f"1-DoF joint can be re-typed (it has nv = {old.nv})")
        if kind == "SPHERICAL":
            jid = new.addJoint(parent, pin.JointModelSpherical(), placement, model.names[j])
        elif kind is not None and kind.startswith("UJOINT_"):
            a, b = kind[-2], kind[-1]
            first = new.addJoint(parent, _AXES[a](), placement, f"{model.names[j]}_{a}")
            jid = new.addJoint(first, _AXES[b](), pin.SE3.Identity(), f"{model.names[j]}_{b}")
            for axis, joint in ((a, first), (b, jid)):
                new.addFrame(pin.Frame(f"{model.names[j]}_{axis}", joint, pin.SE3.Identity(),
                                       pin.FrameType.JOINT), False)
        else:
            sl, sv = _q_slice(model, j), slice(model.idx_vs[j], model.idx_vs[j] + model.nvs[j])
            jid = new.addJoint(parent, old, placement, model.names[j], model.effortLimit[sv],
                               model.velocityLimit[sv], model.lowerPositionLimit[sl],
                               model.upperPositionLimit[sl])
        new.appendBodyToJoint(jid, model.inertias[j], pin.SE3.Identity())
        new_id[j] = jid
        sv_new = slice(new.idx_vs[jid], new.idx_vs[jid] + new.nvs[jid])
        if new.nvs[jid] == model.nvs[j]:
            new.armature[sv_new] = model.armature[model.idx_vs[j]: model.idx_vs[j] + model.nvs[j]]
    for k in range(1, len(model.frames)):
        f = model.frames[k]
        if f.type == pin.FrameType.JOINT and f.name in changes and changes[f.name] != "FIXED" \
                and changes[f.name].startswith("UJOINT_"):
            continue            # replaced by the two axis frames above
        new.addFrame(pin.Frame(f.name, new_id[f.parentJoint], f.placement, f.type, f.inertia), False)
    return new


def _q_slice(model: pin.Model, j: int) -> slice:
    return slice(model.idx_qs[j], model.idx_qs[j] + model.nqs[j])


def freeze(model: pin.Model, joint_ids, q: np.ndarray) -> pin.Model:
    """``model`` with the joints ``joint_ids`` locked at their values in q."""
    return pin.buildReducedModel(model, sorted(int(j) for j in joint_ids), q)


def restrict_configuration(model: pin.Model, reduced: pin.Model, q: np.ndarray) -> np.ndarray:
    """The configuration of ``reduced`` (a tree of ``model`` with joints
    frozen) that agrees with ``q`` on the joints it keeps."""
    out = pin.neutral(reduced)
    for j in range(1, reduced.njoints):
        out[_q_slice(reduced, j)] = q[_q_slice(model, model.getJointId(reduced.names[j]))]
    return out


def frame_id(model: pin.Model, name: str, what: str, mechanism: str) -> int:
    """Id of the Pinocchio frame ``name``; :class:`LoopDefinitionError` naming
    ``what`` refers to it if there is none."""
    if not model.existFrame(name):
        raise LoopDefinitionError(f"{mechanism}: {what} names unknown frame {name!r} (no link, "
                                  "joint or fixed-joint frame of that name)")
    return model.getFrameId(name)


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
