"""The :class:`Mechanism`: a Pinocchio tree, its loop closures and its actuation.

Nothing here knows which mechanism it holds: everything comes from the
description files (:mod:`prr_dyn.model.description`). Loading runs, in
order: the tree (:mod:`prr_dyn.model.build`), assembly at the start
configuration (:mod:`prr_dyn.model.assembly`), the ranks of K and the idle
motions at the assembled configuration, which are locked
(:mod:`prr_dyn.model.mobility`). What happened is in
:attr:`Mechanism.load_report`.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from prr_dyn.errors import ActuationError, MobilityError, ModelFileError, UnsupportedJointError
from prr_dyn.model import assembly, build, closure, mobility
from prr_dyn.model import backend as _backend
from prr_dyn.model import drives as drives_module
from prr_dyn.model.description import Description, read_description
from prr_dyn.model.validation import check_inertia

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from prr_dyn.model.state import State

#: Built-in mechanisms: name → (URDF, YAML side file or None), in ``urdf/``.
BUILTIN = {"prr": ("prr.urdf", None), "five_bar": ("five_bar.urdf", None),
           "five_bar_yaml": ("five_bar.urdf", "five_bar.yaml"),
           "stewart": ("stewart.urdf", None), "delta": ("delta.urdf", None)}


#: The load report lists the start and assembled value of every joint that
#: assembly moved by more than this (rad or m: a milliradian, 0.06°, or a
#: millimetre, a move a drawing shows; smaller ones refine coordinates
#: written to a few digits).
MOVE_REPORTED = 1e-3


@dataclass(frozen=True)
class JointMove:
    """How far assembly moved one joint: ``distance`` (rad or m, ``unit``;
    a ball's rotation angle) from ``start`` to ``assembled`` (values of a
    1-DoF joint, None for balls and continuous joints)."""
    joint: str
    unit: str
    distance: float
    start: float | None
    assembled: float | None

    def __str__(self) -> str:
        if self.start is None:
            return f"{self.joint!r} turned {self.distance:.4g} {self.unit}"
        return f"{self.joint!r} {self.start:.4g} -> {self.assembled:.4g} {self.unit}"


@dataclass
class LoadReport:
    """What loading did.

    Assembly: ``start_residual`` max|Φ| (m, rad) of the start configuration
    (the given q0 or neutral; ``closed`` if within the assembly tolerance
    :data:`~prr_dyn.model.assembly.ASSEMBLY_RESIDUAL`), the start that
    assembled (``start`` 0 = that one, k > 0 the k-th random start),
    whether the reference configuration differs from it (``moved``), its
    closure residual (m, rad), every joint's move (``moves``, largest
    first) and, loaded with ``allow_outside_limits``, the joints outside
    their limits (``outside``: (joint, value, lower, upper), rad or m).
    Then the closure rows and rank of K (rows − rank are redundant), the
    mobility nv − rank K before locking, the idle motions locked and notes
    from the files."""
    start: int = 0
    moved: bool = False
    assembly_residual: float = 0.0
    start_residual: float = 0.0
    moves: tuple = ()
    outside: tuple = ()
    allow_outside_limits: bool = False
    rows: int = 0
    rank: int = 0
    mobility: int = 0
    idle_motions: list = field(default_factory=list)
    notes: tuple = ()

    @property
    def closed(self) -> bool:
        """Whether the start configuration closes the loops (max|Φ| within
        the assembly tolerance)."""
        return self.start_residual <= assembly.ASSEMBLY_RESIDUAL

    def largest_moves(self) -> dict[str, JointMove]:
        """unit ('rad', 'm') → the :class:`JointMove` that moved most in it."""
        out: dict[str, JointMove] = {}
        for m in self.moves:
            if m.unit not in out or m.distance > out[m.unit].distance:
                out[m.unit] = m
        return out

    def lines(self) -> list[str]:
        tol = assembly.ASSEMBLY_RESIDUAL
        largest = self.largest_moves()
        moves = ", ".join(f"{m.distance:.3g} {u} ({m.joint!r})" for u, m in sorted(largest.items())
                          if m.distance > 0) or "0 (no joint moved)"
        if self.closed:
            head = (f"assembly: closed: the start configuration closes the loops (residual "
                    f"{self.start_residual:.1e} <= {tol:g} m or rad), refined to "
                    f"{self.assembly_residual:.1e}")
        else:
            where = "the start" if self.start == 0 else f"random start {self.start}"
            head = (f"assembly: the start configuration does not close the loops (residual "
                    f"{self.start_residual:.3g} m or rad > {tol:g}); assembled from {where} to "
                    f"residual {self.assembly_residual:.1e}")
        out = [f"{head}; largest joint move {moves}"]
        big = [m for m in self.moves if m.distance > MOVE_REPORTED]
        out.append(f"assembly: joints moved more than {MOVE_REPORTED:g} rad or m: "
                   + ("; ".join(str(m) for m in big) if big else "none"))
        if self.outside:
            units = {m.joint: m.unit for m in self.moves}
            out.append("assembly: OUTSIDE THE JOINT LIMITS (loaded with allow_outside_limits): "
                       + "; ".join(f"{j!r} = {v:.4g} {units.get(j, '')} (limits [{lo:.4g}, {hi:.4g}])"
                                   for j, v, lo, hi in self.outside))
        out.append(f"closure: {self.rows} rows, rank {self.rank} ({self.rows - self.rank} redundant), "
                   f"mobility {self.mobility}")
        out += [str(m) for m in self.idle_motions] + list(self.notes)
        return out


def builtin_path(filename: str) -> Path:
    """Path of a file shipped in ``urdf/`` (works for wheels and editable installs)."""
    return Path(str(resources.files("prr_dyn.urdf").joinpath(filename)))


class Mechanism:
    """A closed-chain mechanism in actuated coordinates.

    Usually made by :func:`load`. Construction builds the Pinocchio tree,
    assembles the loops at the start configuration, checks the mobility from
    the ranks of the constraint Jacobian K = [K_a K_p], locks idle motions
    and checks the inertias.

    Parameters
    ----------
    description : Description
        The parsed description files
        (:func:`prr_dyn.model.description.read_description`).
    task_frame : str, optional
        Name of the task frame; default the description's, else the last
        body frame.
    task_coordinates : sequence of str, optional
        Task pose coordinates, distinct names from "x", "y", "z", "rx",
        "ry", "rz"; default the description's, else the first n of them.
    name : str, optional
        Display name; default the description's source.
    q0 : array_like or mapping of str to float, optional
        Where assembly starts: nq values (m | rad), or joint name → value;
        default the description's ``q0``, else all joints 0.

    Raises
    ------
    UnsupportedJointError
        A floating or planar joint (prr-dyn loads a fixed-base tree).
    ActuationError
        No actuated joint, or one that repeats, does not exist, is fixed or
        is not a bounded 1-DoF joint.
    ModelFileError
        Task frame or coordinates unknown or repeated (or a subclass, e.g.
        :class:`~prr_dyn.errors.AssemblyError` when the loops cannot be
        assembled).
    MobilityError
        The actuated coordinates are not independent generalized
        coordinates (under-determined or over-constrained).
    InertiaError
        A body has non-physical inertia, or H (2.8) is not positive
        definite.

    Attributes
    ----------
    name : str
    model : pin.Model
        The spanning tree, with one operational frame per loop anchor
        (after the YAML joint types, merged ball joints and locked idle
        motions, :mod:`prr_dyn.model.build`).
    loops : tuple of :class:`~prr_dyn.model.description.LoopClosure`
    constraint_models : list
        The closures as Pinocchio constraint models
        (``PointAnchorConstraintModel`` / ``FrameAnchorConstraintModel``).
    rigid_constraint_models : pin.StdVec_RigidConstraintModel
        The same as legacy ``RigidConstraintModel`` (CONTACT_3D / 6D), the
        form ``pin.constraintDynamics`` takes.
    actuated_joints, passive_joints : tuple of str
    idx_a, idx_p : np.ndarray of int
        Indices of the actuated / passive coordinates in v (nv).
    idx_qa : np.ndarray of int
        Indices of the actuated coordinates in q (nq ≥ nv: a spherical
        joint has 4 configuration and 3 velocity coordinates).
    revolute_v : np.ndarray of bool
        Per velocity coordinate: angle (rad) or length (m).
    neutral : np.ndarray
        The reference configuration: the assembled configuration nearest
        the start (``q0``, else all joints 0) within the joints' limits
        (:mod:`prr_dyn.model.assembly`).
        It defines the assembly branch (warm start of every closure solve).
    load_report : :class:`LoadReport`
        Assembly, ranks, idle motions locked, notes.
    characteristic_length : float
        L (m): RMS distance of the joint origins and loop anchors from their
        centroid at neutral; homogenizes revolute against prismatic columns.
    task_frame : int, task_coordinates : tuple of str
        Frame and pose coordinates ("x", "y", "z", "rx", "ry", "rz") of the
        task space (planar angles "r*" about a fixed axis).
    """

    def __init__(self, description: Description, *, task_frame: str | None = None,
                 task_coordinates: Sequence[str] | None = None, name: str | None = None,
                 q0: ArrayLike | Mapping[str, float] | None = None,
                 allow_outside_limits: bool = False) -> None:
        self.description = description
        self.name = name or description.source
        self._task_request = (task_frame or description.task_frame,
                              task_coordinates or description.task_coordinates)
        tree, balls = build.build_tree(description, self.name)
        self._init_tree(tree)
        self.load_report = LoadReport(notes=description.notes + tuple(
            f"revolutes {list(b)} (concurrent, massless links) merged into spherical joint {b[-1]!r}"
            for b in balls) + drives_module.passive_friction_notes(description, self.actuated_joints))
        q_ref = self._assemble(description.q0 if q0 is None else q0,
                               allow_outside_limits or description.allow_outside_limits)
        q_ref = self._lock_idle_motions(q_ref)
        self.neutral = closure.solve(self, self.data, q_ref[self.idx_qa], q_ref)
        self._set_scales(self.neutral)
        check_inertia(self)

    # -- construction -----------------------------------------------------
    def _init_tree(self, model: pin.Model, q_scales: np.ndarray | None = None) -> None:
        """Everything that depends on the tree: frames, actuation, task, scales."""
        bad = [model.names[j] for j in range(1, model.njoints)
               if model.joints[j].shortname() in ("JointModelFreeFlyer", "JointModelPlanar")]
        if bad:
            raise UnsupportedJointError(f"{self.name}: joints {bad} are floating/planar; prr-dyn loads a "
                                 "fixed-base tree")
        self.model = model
        self.loops = self.description.loops
        self.loop_frames = build.add_loop_frames(model, self.loops, self.name)
        self.loop_of_row = [lf.name for lf in self.loop_frames
                            for _ in range(6 if lf.kind == "frame" else 3)]
        self.data = model.createData()
        self._set_actuation(self.description.actuated)
        drives = [self.description.drives.get(j) for j in self.actuated_joints]
        #: reflected motor inertia N²J_m (kg | kg·m²) per actuated joint, from the
        #: transmissions (0 if none)
        self.drive_armature = np.array([d.armature if d else 0.0 for d in drives])
        #: the declared friction of the actuated drives (joint side + motor side
        #: reflected, :func:`prr_dyn.model.drives.drive_friction`)
        self.drive_friction = drives_module.drive_friction(self.description, self.actuated_joints,
                                                           self.name)
        #: viscous damping b_j + N²b_m (N·s/m | N·m·s/rad) per actuated joint:
        #: the viscous part of :attr:`drive_friction`
        self.drive_damping = self.drive_friction.viscous.copy()
        self._set_task(*self._task_request)
        self.constraint_models, self.rigid_constraint_models = build.constraint_models(model, self.loop_frames)
        self._set_scales(pin.neutral(model) if q_scales is None else q_scales)

    def _assemble(self, q0: ArrayLike | Mapping[str, float] | None,
                  allow_outside_limits: bool) -> np.ndarray:
        done = assembly.assemble(self, q0, allow_outside_limits=allow_outside_limits)
        q, model = done.q, self.model
        dv = pin.difference(model, done.start_q, q)
        moves = []
        for j in range(1, model.njoints):
            if model.nvs[j] == 0:
                continue
            distance = float(np.linalg.norm(dv[model.idx_vs[j]: model.idx_vs[j] + model.nvs[j]]))
            scalar = model.nqs[j] == 1
            i = model.idx_qs[j]
            moves.append(JointMove(model.names[j], "rad" if is_revolute(model, j) else "m", distance,
                                   float(done.start_q[i]) if scalar else None,
                                   float(q[i]) if scalar else None))
        report = self.load_report
        report.start, report.assembly_residual = done.start, done.residual
        report.start_residual, report.outside = done.start_residual, done.outside
        report.allow_outside_limits = allow_outside_limits
        report.moves = tuple(sorted(moves, key=lambda m: -m.distance))
        report.moved = bool(np.linalg.norm(dv) > 0)
        self._set_scales(q)
        return q

    def _lock_idle_motions(self, q: np.ndarray) -> np.ndarray:
        """Ranks at the assembled q; idle motions locked
        (:func:`prr_dyn.model.mobility.lock_idle_motions`). Returns q (of the
        reduced tree if joints were locked)."""
        if not self.loop_frames:
            if self.n_p:
                raise MobilityError(
                    f"{self.name}: under-determined: no loop closure fixes the passive joints "
                    f"{list(self.passive_joints)} (actuate them or close a loop)")
            return q
        ranks, idle, locked = mobility.lock_idle_motions(self, q, self._task_request[0] is not None)
        report = self.load_report
        report.rows, report.rank, report.mobility = ranks["rows"], ranks["rank"], ranks["mobility"]
        if locked is None:
            return q
        report.idle_motions = idle
        self._init_tree(*locked)
        after = mobility.check_ranks(self, locked[1])
        if after["null"].shape[1]:
            raise MobilityError(f"{self.name}: {after['null'].shape[1]} free motion(s) remain after "
                                f"locking the idle motions ({[str(m) for m in idle]})")
        return locked[1]

    def _set_actuation(self, actuated: Sequence[str]) -> None:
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
        #: velocity (idx_a, idx_p) and configuration (idx_qa) indices; nq ≠ nv
        #: for spherical joints, actuated joints are 1-DoF with nq = nv = 1
        self.idx_a = np.array([model.idx_vs[model.getJointId(j)] for j in self.actuated_joints], int)
        self.idx_qa = np.array([model.idx_qs[model.getJointId(j)] for j in self.actuated_joints], int)
        self.idx_p = np.array([model.idx_vs[model.getJointId(j)] + k for j in self.passive_joints
                               for k in range(model.nvs[model.getJointId(j)])], int)
        self.n, self.n_p = len(self.idx_a), len(self.idx_p)
        #: True for velocity coordinates of revolute joints (rad), False for prismatic (m)
        self.revolute_v = np.array([is_revolute(model, j) for j in range(1, model.njoints)
                                    for _ in range(model.nvs[j])], bool)
        bad = [j for j in self.actuated_joints if model.nqs[model.getJointId(j)] != 1]
        if bad:
            raise ActuationError(f"{self.name}: actuated joints {bad} have nq != 1 (continuous "
                                 "joints): actuate a bounded 'revolute' joint")

    def _set_task(self, frame: str | None, coordinates: Sequence[str] | None) -> None:
        if frame is None:
            bodies = [i for i, f in enumerate(self.model.frames) if f.type == pin.FrameType.BODY]
            frame = self.model.frames[bodies[-1]].name
        self.task_frame = build.frame_id(self.model, frame, "the task", self.name)
        coords = tuple(coordinates) if coordinates else ("x", "y", "z", "rx", "ry", "rz")[: self.n]
        rows = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
        bad = [c for c in coords if c not in rows]
        if bad or len(set(coords)) != len(coords):
            raise ModelFileError(f"{self.name}: task coordinates {list(coords)} must be distinct "
                                 f"names from {list(rows)}")
        self.task_coordinates = coords
        self.task_rows = np.array([rows[c] for c in coords], int)

    def _set_scales(self, q: np.ndarray) -> None:
        data = self.data
        pin.framesForwardKinematics(self.model, data, q)
        points: list | np.ndarray = [data.oMi[j].translation for j in range(1, self.model.njoints)]
        points += [data.oMf[lf.pred_frame].translation for lf in self.loop_frames]
        points = np.array(points)
        L = float(np.sqrt(np.mean(np.sum((points - points.mean(0)) ** 2, axis=1)))) if len(points) > 1 else 1.0
        self.characteristic_length = max(L, 1e-3)
        self.passive_column_scale = np.where(self.revolute_v[self.idx_p], 1.0 / self.characteristic_length, 1.0)
        self.row_scale = np.array([1.0 if (k % 6 if lf.kind == "frame" else 0) < 3
                                   else self.characteristic_length
                                   for lf in self.loop_frames
                                   for k in range(6 if lf.kind == "frame" else 3)])

    # -- queries ------------------------------------------------------------
    #: Default back end of :meth:`state`, "compiled" or "pinocchio"
    #: (:mod:`prr_dyn.model.backend`); set it on one mechanism to change its default.
    backend = "compiled"
    #: Lazy hook: the compiled queries, built on first use by :mod:`prr_dyn.model.backend`.
    _queries: Any = None

    def state(self, q_a: ArrayLike, v_a: ArrayLike | None = None, q_guess: ArrayLike | None = None, *,
              backend: str | None = None) -> State:
        """The consistent state at actuated coordinates ``q_a``.

        Solves the loop closure for the passive coordinates and evaluates
        T, Ṫ, H (2.8), C (2.9) and G at (q_a, v_a).

        Parameters
        ----------
        q_a : array_like, shape (n,)
            Actuated coordinates (m | rad).
        v_a : array_like, shape (n,), optional
            Actuated velocities (m/s | rad/s); default zero.
        q_guess : array_like, shape (nq,), optional
            Full configuration that warm-starts the Newton solve of the
            closure; default :attr:`neutral`.
        backend : {"compiled", "pinocchio"}, optional
            Default :attr:`backend`; see :mod:`prr_dyn.model.backend`.

        Returns
        -------
        State
            q, v, K, T, Ṫ, H, C, G at this state
            (:class:`~prr_dyn.model.state.State`).

        Raises
        ------
        InputValueError
            A wrong shape, NaN or inf, or an unknown ``backend``.
        ClosureError
            The loops do not close at ``q_a``.
        SingularConfiguration
            The passive coordinates are not locally determined by ``q_a``.
        """
        return _backend.state(self, q_a, v_a, q_guess, backend)

    def __repr__(self) -> str:
        return (f"Mechanism({self.name!r}: {self.n} actuated {list(self.actuated_joints)}, "
                f"{self.n_p} passive, {len(self.loops)} loop(s), nv={self.model.nv})")


def is_revolute(model: pin.Model, joint_id: int) -> bool:
    """Whether a joint's velocity coordinates are angular (rad/s: revolute,
    continuous, spherical, universal) rather than linear (m/s)."""
    short = model.joints[joint_id].shortname()
    return short.startswith(("JointModelR", "JointModelSpherical", "JointModelUniversal"))


def load(model: str | Path | None = None, yaml_path: str | Path | None = None, *,
         actuated: Sequence[str] | None = None, task_frame: str | None = None,
         task_coordinates: Sequence[str] | None = None,
         q0: ArrayLike | Mapping[str, float] | None = None,
         allow_outside_limits: bool = False) -> Mechanism:
    """Load a mechanism.

    ``load()`` gives the built-in P-R-R; ``load("five_bar")`` another
    built-in (see :data:`BUILTIN`); ``load(path)`` any URDF with ``<loop>``
    and ``<transmission>`` elements; ``load(path, yaml_path)`` a URDF with
    an Extended-URDF YAML side file. ``actuated`` (joint names) overrides the
    declared actuation, e.g. for a serial robot without transmissions.
    ``q0`` (nq values, or a mapping joint name → value) is where assembly
    starts (default the YAML key ``q0``, else neutral). Assembly stays
    within the joints' position limits; ``allow_outside_limits`` (or the
    YAML key of that name) accepts an assembly outside them, which the
    load report then lists, where otherwise
    :class:`~prr_dyn.errors.OutsideLimitsError` refuses it. Raises a
    subclass of :class:`~prr_dyn.errors.PrrDynError` naming the cause on
    bad input.

    Parameters
    ----------
    model : str or Path, optional
        A built-in name (a key of :data:`BUILTIN`) or the path of a URDF
        file; default ``"prr"``.
    yaml_path : str or Path, optional
        Extended-URDF YAML side file (``closed_loop``, ``type``,
        ``name_mot``); it replaces the URDF's ``<loop>`` and
        ``<transmission>`` elements.
    actuated : sequence of str, optional
        Names of the actuated joints, overriding the declared actuation.
    task_frame : str, optional
        Name of the task frame (default the ``<task>`` element's, else the
        last body frame).
    task_coordinates : sequence of str, optional
        Task pose coordinates from "x", "y", "z", "rx", "ry", "rz".
    q0 : array_like or mapping of str to float, optional
        Start of assembly: nq values (m | rad) or joint name → value.
    allow_outside_limits : bool, optional
        Accept an assembled configuration outside the joints' URDF limits
        (default False: refused); the load report then lists the joints.

    Returns
    -------
    Mechanism
        The loaded mechanism; ``mech.load_report`` says what loading did.

    Raises
    ------
    ModelFileError
        A file is missing, unreadable or malformed, or declares entities
        (:class:`~prr_dyn.errors.UnsafeXMLError`); subclasses name a bad
        tree, joint or loop, or an assembly that fails.
    OutsideLimitsError
        The loops close only outside some joints' limits (a typo in a loop
        origin, usually); it names the joints, their values and limits, and
        the loops that forced them.
    ActuationError, MobilityError, InertiaError, UnsupportedJointError
        As for :class:`Mechanism`.

    Examples
    --------
    >>> import prr_dyn
    >>> mech = prr_dyn.load()
    >>> mech.n
    3
    """
    name = None
    if model is None:
        model = "prr"
    if isinstance(model, str) and model in BUILTIN and not Path(model).is_file():
        name = model
        urdf_file, yaml_file = BUILTIN[model]
        model = builtin_path(urdf_file)
        if yaml_path is None:
            yaml_path = builtin_path(yaml_file) if yaml_file else None
    description = read_description(model, yaml_path)
    if actuated is not None:
        description = replace(description, actuated=tuple(actuated))
    return Mechanism(description, task_frame=task_frame, task_coordinates=task_coordinates,
                     name=name or Path(model).stem, q0=q0,
                     allow_outside_limits=allow_outside_limits)
