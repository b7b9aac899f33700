"""The :class:`Mechanism`: a Pinocchio tree, its loop closures and its actuation.

Nothing here knows which mechanism it holds: everything comes from the
description files (:mod:`prr_dyn.model.description`). At load the structural rank
of the closure Jacobian K = [K_a K_p] is found once (thesis ch. 2: the
actuated coordinates must be a set of independent generalized coordinates):

* rank K_p < n_p: the actuated coordinates do not determine the passive
  ones (under-determined) → :class:`~prr_dyn.errors.MobilityError`;
* rank K > rank K_p: the loops also restrict the actuated coordinates
  (over-constrained) → :class:`~prr_dyn.errors.MobilityError`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from prr_dyn.model import closure
from prr_dyn.model.description import Description, read_description
from prr_dyn.errors import (ActuationError, LoopDefinitionError, ModelFileError, MobilityError,
                     UnsupportedJointError)

#: Built-in mechanisms: name → (URDF, YAML side file or None), in ``urdf/``.
BUILTIN = {"prr": ("prr.urdf", None), "five_bar": ("five_bar.urdf", None),
           "five_bar_yaml": ("five_bar.urdf", "five_bar.yaml"),
           "stewart": ("stewart.urdf", None), "delta": ("delta.urdf", None)}

#: Relative singular-value cut for the structural rank at load.
RANK_TOLERANCE = 1e-9

#: A neutral configuration whose closure residual exceeds this (m or rad) is
#: "not assembled": the files are inconsistent.
ASSEMBLY_TOLERANCE = 1e-6


@dataclass(frozen=True)
class LoopFrames:
    """A loop closure as two operational frames of the ``pin.Model``."""
    name: str
    kind: str          # "point" or "frame"
    pred_frame: int
    succ_frame: int


def builtin_path(filename: str) -> Path:
    """Path of a file shipped in ``urdf/`` (works for wheels and editable installs)."""
    return Path(str(resources.files("prr_dyn.urdf").joinpath(filename)))


class Mechanism:
    """A closed-chain mechanism in actuated coordinates.

    Attributes
    ----------
    name : str
    model : pin.Model
        The spanning tree, with one operational frame per loop anchor.
    loops : tuple of :class:`~prr_dyn.model.description.LoopClosure`
    constraint_models : list
        The closures as Pinocchio constraint models
        (``PointAnchorConstraintModel`` / ``FrameAnchorConstraintModel``).
    rigid_constraint_models : pin.StdVec_RigidConstraintModel
        The same as legacy ``RigidConstraintModel`` (CONTACT_3D / 6D), the
        form ``pin.constraintDynamics`` takes.
    actuated_joints, passive_joints : tuple of str
    idx_a, idx_p : np.ndarray of int
        Indices of the actuated / passive coordinates in q and v (nq = nv).
    revolute_v : np.ndarray of bool
        Per velocity coordinate: angle (rad) or length (m).
    neutral : np.ndarray
        The assembled configuration with all actuated values 0; it defines
        the assembly branch (warm start of every closure solve).
    characteristic_length : float
        L (m): RMS distance of the joint origins and loop anchors from their
        centroid at neutral; homogenizes revolute against prismatic columns.
    task_frame : int, task_coordinates : tuple of str
        Frame and pose coordinates ("x", "y", "z", "rx", "ry", "rz") of the
        task space (planar angles "r*" about a fixed axis).
    """

    def __init__(self, description: Description, *, task_frame: str | None = None,
                 task_coordinates=None, name: str | None = None):
        self.description = description
        self.name = name or description.source
        try:
            model = pin.buildModelFromXML(description.urdf_xml)
        except (RuntimeError, ValueError) as exc:
            raise ModelFileError(f"{description.source}: Pinocchio cannot build the tree: {exc}") from None
        bad = [model.names[j] for j in range(1, model.njoints) if model.nqs[j] != model.nvs[j]]
        if bad:
            raise UnsupportedJointError(
                f"{self.name}: joints {bad} have nq != nv (URDF 'continuous' or 'floating'); "
                "prr-dyn works in coordinates with nq = nv: use 'revolute' with limits")
        self.model = model
        self.loops = description.loops
        self.loop_frames = tuple(self._add_loop_frames(lp) for lp in self.loops)
        self.loop_of_row = [lf.name for lf in self.loop_frames
                            for _ in range(6 if lf.kind == "frame" else 3)]
        self.data = model.createData()
        self._set_actuation(description.actuated)
        drives = [description.drives.get(j) for j in self.actuated_joints]
        #: reflected motor inertia N²J_m (kg | kg·m²) and viscous damping N²b_m
        #: (N·s/m | N·m·s/rad) per actuated joint, from the transmissions (0 if none)
        self.drive_armature = np.array([d.armature if d else 0.0 for d in drives])
        self.drive_damping = np.array([d.damping if d else 0.0 for d in drives])
        self._set_task(task_frame or description.task_frame,
                       task_coordinates or description.task_coordinates)
        self.constraint_models, self.rigid_constraint_models = self._pinocchio_constraints()
        self._set_scales(np.zeros(model.nq))
        self._check_assembled()
        self._check_mobility()
        self.neutral = self._assemble_neutral()
        self._set_scales(self.neutral)

    # -- construction -----------------------------------------------------
    def _frame(self, name: str, what: str) -> int:
        if not self.model.existFrame(name):
            raise LoopDefinitionError(f"{self.name}: {what} names unknown frame/link {name!r}")
        return self.model.getFrameId(name)

    def _add_loop_frames(self, loop) -> LoopFrames:
        ids = []
        for role, anchor in (("pred", loop.predecessor), ("succ", loop.successor)):
            link = self.model.frames[self._frame(anchor.frame, f"loop {loop.name!r}")]
            placement = link.placement * pin.SE3(anchor.rotation, anchor.translation)
            frame = pin.Frame(f"loop__{loop.name}__{role}", link.parentJoint,
                              placement, pin.FrameType.OP_FRAME)
            ids.append(self.model.addFrame(frame, False))
        pred_joint = self.model.frames[ids[0]].parentJoint
        succ_joint = self.model.frames[ids[1]].parentJoint
        if pred_joint == succ_joint:
            raise LoopDefinitionError(f"{self.name}: loop {loop.name!r} joins two frames of the "
                                      "same body: it closes no loop")
        return LoopFrames(loop.name, loop.kind, ids[0], ids[1])

    def _set_actuation(self, actuated) -> None:
        model = self.model
        if not actuated:
            raise ActuationError(f"{self.name}: no actuated joint declared "
                                 "(<transmission> elements or 'name_mot')")
        if len(set(actuated)) != len(actuated):
            raise ActuationError(f"{self.name}: actuated joints {list(actuated)} repeat a joint")
        fixed = {f.name for f in model.frames if f.type == pin.FrameType.FIXED_JOINT}
        for j in actuated:
            if not model.existJointName(j) and j in fixed:
                raise ActuationError(f"{self.name}: actuated joint {j!r} is a fixed joint (0 DoF)")
            if not model.existJointName(j):
                raise ActuationError(f"{self.name}: actuated joint {j!r} does not exist in the tree "
                                     f"(joints: {list(model.names)[1:]})")
            if model.nvs[model.getJointId(j)] != 1:
                raise ActuationError(f"{self.name}: actuated joint {j!r} is not a 1-DoF joint")
        self.actuated_joints = tuple(actuated)
        self.passive_joints = tuple(model.names[j] for j in range(1, model.njoints)
                                    if model.names[j] not in actuated and model.nvs[j] > 0)
        self.idx_a = np.array([model.idx_vs[model.getJointId(j)] for j in self.actuated_joints], int)
        self.idx_p = np.array([model.idx_vs[model.getJointId(j)] + k for j in self.passive_joints
                               for k in range(model.nvs[model.getJointId(j)])], int)
        self.n, self.n_p = len(self.idx_a), len(self.idx_p)
        #: True for velocity coordinates of revolute joints (rad), False for prismatic (m)
        self.revolute_v = np.array([is_revolute(model, j) for j in range(1, model.njoints)
                                    for _ in range(model.nvs[j])], bool)

    def _set_task(self, frame, coordinates) -> None:
        if frame is None:
            bodies = [i for i, f in enumerate(self.model.frames) if f.type == pin.FrameType.BODY]
            frame = self.model.frames[bodies[-1]].name
        self.task_frame = self._frame(frame, "the task")
        coords = tuple(coordinates) if coordinates else ("x", "y", "z", "rx", "ry", "rz")[: self.n]
        rows = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
        bad = [c for c in coords if c not in rows]
        if bad or len(set(coords)) != len(coords):
            raise ModelFileError(f"{self.name}: task coordinates {list(coords)} must be distinct "
                                 f"names from {list(rows)}")
        self.task_coordinates = coords
        self.task_rows = np.array([rows[c] for c in coords], int)

    def _pinocchio_constraints(self):
        cms, rcms = [], pin.StdVec_RigidConstraintModel()
        for lf in self.loop_frames:
            f1, f2 = self.model.frames[lf.pred_frame], self.model.frames[lf.succ_frame]
            args = (self.model, f1.parentJoint, f1.placement, f2.parentJoint, f2.placement)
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

    def _set_scales(self, q: np.ndarray) -> None:
        data = self.data
        pin.framesForwardKinematics(self.model, data, q)
        points = [data.oMi[j].translation for j in range(1, self.model.njoints)]
        points += [data.oMf[lf.pred_frame].translation for lf in self.loop_frames]
        points = np.array(points)
        L = float(np.sqrt(np.mean(np.sum((points - points.mean(0)) ** 2, axis=1)))) if len(points) > 1 else 1.0
        self.characteristic_length = max(L, 1e-3)
        self.passive_column_scale = np.where(self.revolute_v[self.idx_p], 1.0 / self.characteristic_length, 1.0)
        self.row_scale = np.array([1.0 if (k % 6 if lf.kind == "frame" else 0) < 3
                                   else self.characteristic_length
                                   for lf in self.loop_frames
                                   for k in range(6 if lf.kind == "frame" else 3)])

    def _check_mobility(self) -> None:
        """Structural rank of K at the zero configuration and random ones."""
        if not self.loop_frames:
            if self.n_p:
                raise MobilityError(
                    f"{self.name}: under-determined: no loop closure fixes the passive joints "
                    f"{list(self.passive_joints)} (actuate them or close a loop)")
            return
        rng = np.random.default_rng(0)
        rank, rank_p = 0, 0
        for k in range(4):
            q = np.zeros(self.model.nq) if k == 0 else rng.uniform(-0.3, 0.3, self.model.nq)
            K = self._K(q)
            rank = max(rank, _rank(K))
            rank_p = max(rank_p, _rank(K[:, self.idx_p]))
        if rank_p < self.n_p:
            raise MobilityError(
                f"{self.name}: under-determined: the loops fix only {rank_p} of the {self.n_p} passive "
                f"coordinates {list(self.passive_joints)}; the actuated joints "
                f"{list(self.actuated_joints)} leave {self.n_p - rank_p} degree(s) of freedom free")
        if rank > rank_p:
            raise MobilityError(
                f"{self.name}: over-constrained: the loops impose {rank} independent constraints but "
                f"only {rank_p} act on the passive coordinates, so they restrict the actuated joints "
                f"{list(self.actuated_joints)} (mobility {self.model.nv - rank} < {self.n} actuated)")

    def _K(self, q):
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return closure.jacobian(self, self.data)

    def _check_assembled(self) -> None:
        r0 = closure.residual(self, self.data, np.zeros(self.model.nq))
        if r0.size and not np.abs(r0).max() <= ASSEMBLY_TOLERANCE:
            worst = self.loop_of_row[int(np.argmax(np.abs(np.nan_to_num(r0, nan=np.inf))))]
            raise LoopDefinitionError(
                f"{self.name}: loop {worst!r} is not closed at the neutral configuration "
                f"(all joints 0): residual {np.abs(r0).max():.3g} > {ASSEMBLY_TOLERANCE:g}")

    def _assemble_neutral(self) -> np.ndarray:
        q0 = np.zeros(self.model.nq)
        self.neutral = q0
        return closure.solve(self, self.data, np.zeros(self.n), q0)

    # -- queries ------------------------------------------------------------
    def state(self, q_a, v_a=None, q_guess=None):
        """The consistent :class:`~prr_dyn.model.state.State` at actuated
        coordinates ``q_a`` (m or rad) and velocities ``v_a``."""
        from prr_dyn.model.state import State
        return State(self, q_a, v_a, q_guess)

    def __repr__(self) -> str:
        return (f"Mechanism({self.name!r}: {self.n} actuated {list(self.actuated_joints)}, "
                f"{self.n_p} passive, {len(self.loops)} loop(s), nv={self.model.nv})")


def is_revolute(model: pin.Model, joint_id: int) -> bool:
    """Whether a joint's coordinate is an angle (rad) rather than a length (m)."""
    return model.joints[joint_id].shortname().startswith("JointModelR")


def _rank(A: np.ndarray) -> int:
    if A.size == 0:
        return 0
    s = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(s > RANK_TOLERANCE * max(s[0], 1e-300)))


def load(model: str | Path | None = None, yaml_path: str | Path | None = None, *,
         actuated=None, task_frame: str | None = None, task_coordinates=None) -> Mechanism:
    """Load a mechanism.

    ``load()`` gives the built-in P-R-R; ``load("five_bar")`` another
    built-in (see :data:`BUILTIN`); ``load(path)`` any URDF with ``<loop>``
    and ``<transmission>`` elements; ``load(path, yaml_path)`` a URDF with
    an Extended-URDF YAML side file. ``actuated`` (joint names) overrides the
    declared actuation, e.g. for a serial robot without transmissions. Raises a subclass of
    :class:`~prr_dyn.errors.PrrDynError` naming the cause on bad input.
    """
    name = None
    if model is None:
        model = "prr"
    if isinstance(model, str) and model in BUILTIN and not Path(model).exists():
        name = model
        urdf_file, yaml_file = BUILTIN[model]
        model = builtin_path(urdf_file)
        if yaml_path is None:
            yaml_path = builtin_path(yaml_file) if yaml_file else None
    description = read_description(model, yaml_path)
    if actuated is not None:
        description = replace(description, actuated=tuple(actuated))
    return Mechanism(description, task_frame=task_frame, task_coordinates=task_coordinates,
                     name=name or Path(model).stem)
