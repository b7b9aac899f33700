"""A mechanism as MJCF, for cross-checking and visualizing in MuJoCo.

:func:`to_mjcf` writes the mechanism's ``pin.Model`` (the spanning tree as
Pinocchio built it from the URDF, fixed links already merged) and its loop
closures as an MJCF document:

* one ``<body>`` per moving body, placed at its Pinocchio joint frame at
  q = 0, its ``<joint>`` at the body origin (``hinge`` / ``slide`` / ``ball``);
  inertias exact (mass, centre of mass and ``fullinertia`` about the centre of
  mass, all numbers with 17 significant digits, ``inertiafromgeom="false"``);
* a massless moving body with exactly one child body is merged into that
  child: MuJoCo refuses moving bodies without mass, and a body may carry
  several joints, applied in order about anchors and axes in the body frame,
  which reproduces the tree's kinematics exactly (X_BC J_C(q) = J'(q) X_BC with
  J' the same joint about the transformed axis through the transformed
  anchor);
* each loop anchor as a ``<site>``, each loop as a site-based equality:
  ``connect`` for a point loop (revolute or spherical cut), ``weld`` for a
  6d loop (needs MuJoCo ≥ 3.2.4);
* one ``<motor>`` per actuated joint (gear 1: ctrl is the joint force, N or
  N·m, clipped at the URDF ``effort``), the drive's reflected armature
  (kg | kg·m²) and viscous damping (N·s/m | N·m·s/rad) on that joint, and
  its declared Coulomb friction F_c (N | N·m) as MuJoCo's ``frictionloss``
  (MuJoCo's dry friction is a constraint, not prr-dyn's tanh-smoothed
  force, and has no Stribeck term: a declared static friction F_s ≠ F_c
  is not exported);
* a keyframe ``assembled`` at the mechanism's assembled reference
  configuration (:attr:`~prr_dyn.model.mechanism.Mechanism.neutral`);
* gravity from the model, collisions off (the description has no geometry
  to collide).

MuJoCo's equality constraints are soft. :data:`DEFAULT_SOLREF` and
:data:`DEFAULT_SOLIMP` make them as stiff as a 0.5 ms step allows; the
deviation they leave from prr-dyn's exact closure is measured by
``scripts/compare_mujoco.py`` and bounded in ``tests/test_mjcf.py``.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from lxml import etree

from prr_dyn.errors import InputValueError, UnsupportedJointError
from prr_dyn.model.build import body_name

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from prr_dyn.model.mechanism import Mechanism

__all__ = ["to_mjcf", "write_mjcf", "qpos_from_q", "DEFAULT_TIMESTEP", "DEFAULT_SOLREF",
           "DEFAULT_SOLIMP", "MASSLESS"]

#: Integration step written into ``<option>`` (s).
DEFAULT_TIMESTEP = 5e-4
#: Equality-constraint reference: time constant (s) and damping ratio. MuJoCo
#: needs a time constant ≥ 2 timesteps to stay stable; 1 ms at a 0.5 ms step.
DEFAULT_SOLREF = (1e-3, 1.0)
#: Equality-constraint impedance (d0, d_width, width, midpoint, power): 0.9999
#: throughout makes the constraint as hard as MuJoCo's soft model allows.
DEFAULT_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: A body lighter than this (kg) counts as massless and is merged into its child.
MASSLESS = 1e-12


def _fmt(x: ArrayLike) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(x))


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = pin.Quaternion(R)
    q.normalize()
    return np.array([q.w, q.x, q.y, q.z])


@dataclass
class _Joint:
    name: str
    kind: str                 # "hinge", "slide", "ball"
    pin_id: int
    anchor: np.ndarray        # in the MJCF body frame (m)
    axis: np.ndarray          # in the MJCF body frame (unit)


@dataclass
class _Body:
    name: str
    placement: pin.SE3                      # relative to the parent MJCF body
    joints: list = field(default_factory=list)
    inertia: pin.Inertia = field(default_factory=pin.Inertia.Zero)
    sites: list = field(default_factory=list)       # (name, SE3 in body frame)
    children: list = field(default_factory=list)


def _joint_kind(model: pin.Model, j: int) -> tuple[str, np.ndarray]:
    """(kind, axis in the joint frame) of Pinocchio joint ``j``."""
    jm = model.joints[j]
    short = jm.shortname()
    basis = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}
    if short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        return "hinge", basis[short[-1]]
    if short in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return "hinge", basis[short[-1]]
    if short in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        return "slide", basis[short[-1]]
    if short == "JointModelRevoluteUnaligned":
        return "hinge", np.asarray(jm.extract().axis, float)
    if short == "JointModelRevoluteUnboundedUnaligned":
        return "hinge", np.asarray(jm.extract().axis, float)
    if short == "JointModelPrismaticUnaligned":
        return "slide", np.asarray(jm.extract().axis, float)
    if short == "JointModelSpherical":
        return "ball", np.zeros(3)
    raise UnsupportedJointError(f"joint {model.names[j]!r} ({short}) has no MJCF equivalent")


def _tree(mech: Mechanism) -> _Body:
    """The MJCF body tree of ``mech`` (before merging), rooted at the world."""
    model = mech.model
    world = _Body("world", pin.SE3.Identity())
    bodies = {0: world}
    for j in range(1, model.njoints):
        kind, axis = _joint_kind(model, j)
        b = _Body(body_name(model, j), model.jointPlacements[j].copy(),
                  [_Joint(model.names[j], kind, j, np.zeros(3), axis)], model.inertias[j].copy())
        bodies[j] = b
        bodies[model.parents[j]].children.append(b)
    for lf in mech.loop_frames:
        for role, fid in (("pred", lf.pred_frame), ("succ", lf.succ_frame)):
            f = model.frames[fid]
            bodies[f.parentJoint].sites.append((f"{lf.name}__{role}", f.placement.copy()))
    f = model.frames[mech.task_frame]
    bodies[f.parentJoint].sites.append(("task", f.placement.copy()))
    return world


def _merge_massless(body: _Body, mass_threshold: float = MASSLESS) -> None:
    """Merge every massless moving body into its single child, in place."""
    for child in body.children:
        _merge_massless(child, mass_threshold)
    merged = []
    for b in body.children:
        while b.inertia.mass < mass_threshold:
            if len(b.children) != 1:
                raise UnsupportedJointError(
                    f"body {b.name!r} is massless and has {len(b.children)} child bodies: MuJoCo "
                    "refuses massless moving bodies and it cannot be merged into one neighbour")
            c = b.children[0]
            X = c.placement                        # child frame in b's frame
            for jt in c.joints:
                b.joints.append(_Joint(jt.name, jt.kind, jt.pin_id, X.act(jt.anchor),
                                       X.rotation @ jt.axis))
            b.inertia = b.inertia + X.act(c.inertia)
            b.sites += [(n, X * M) for n, M in c.sites]
            for gc in c.children:
                gc.placement = X * gc.placement
            b.children = c.children
            b.name = c.name
        merged.append(b)
    body.children = merged


def qpos_from_q(mech: Mechanism, q: ArrayLike) -> np.ndarray:
    """MuJoCo qpos of a Pinocchio configuration ``q``.

    Same joint order; quaternions (x, y, z, w) → (w, x, y, z), unbounded
    revolutes (cos, sin) → angle (rad).

    Parameters
    ----------
    mech : Mechanism
        The mechanism.
    q : array_like, shape (nq,)
        Pinocchio configuration (m | rad | unit quaternion).

    Returns
    -------
    numpy.ndarray
        MuJoCo ``qpos`` of the model :func:`to_mjcf` writes.
    """
    model = mech.model
    q = np.asarray(q, float)
    out = []
    for j in range(1, model.njoints):
        iq, nq = model.idx_qs[j], model.nqs[j]
        short = model.joints[j].shortname()
        if short == "JointModelSpherical":
            x, y, z, w = q[iq:iq + 4]
            out += [w, x, y, z]
        elif nq == 2:
            out.append(np.arctan2(q[iq + 1], q[iq]))
        else:
            out += list(q[iq:iq + nq])
    return np.array(out)


def to_mjcf(mech: Mechanism, *, timestep: float = DEFAULT_TIMESTEP,
            solref: Sequence[float] | np.ndarray = DEFAULT_SOLREF,
            solimp: Sequence[float] | np.ndarray = DEFAULT_SOLIMP, joint_limits: bool = True) -> str:
    """The MJCF document (str) of a :class:`~prr_dyn.model.mechanism.Mechanism`.

    ``timestep`` (s), ``solref`` (time constant s, damping ratio) and
    ``solimp`` (MuJoCo's five impedance numbers) apply to every loop's
    equality constraint. ``joint_limits`` writes the URDF position limits as
    joint ranges (prr-dyn's own simulator does not enforce them, so a
    comparison with it exports without). Raises :class:`~prr_dyn.errors.UnsupportedJointError`
    for a joint MuJoCo cannot express or a massless body that cannot be
    merged, :class:`~prr_dyn.errors.InputValueError` for a loop kind MuJoCo
    cannot express (naming the loop) or bad options.

    Parameters
    ----------
    mech : Mechanism
        The mechanism to write.
    timestep : float, optional
        MuJoCo integration step (s); default :data:`DEFAULT_TIMESTEP`.
    solref : sequence of 2 floats, optional
        Equality-constraint time constant (s) and damping ratio; default
        :data:`DEFAULT_SOLREF`.
    solimp : sequence of 5 floats, optional
        MuJoCo's impedance numbers (d0, d_width, width, midpoint, power);
        default :data:`DEFAULT_SOLIMP`.
    joint_limits : bool, optional
        Write the URDF position limits (m | rad) as joint ranges.

    Returns
    -------
    str
        The MJCF document.

    Raises
    ------
    UnsupportedJointError
        A joint MuJoCo cannot express, or a massless body with other than
        one child.
    InputValueError
        A non-positive ``timestep``, malformed ``solref``/``solimp``, or a
        loop kind without a MuJoCo equality (connect or weld).
    """
    if not (np.isfinite(timestep) and timestep > 0):
        raise InputValueError(f"timestep must be > 0 s, got {timestep!r}")
    solref, solimp = np.asarray(solref, float), np.asarray(solimp, float)
    if solref.shape != (2,) or solimp.shape != (5,) or not np.all(np.isfinite(solref)) \
            or not np.all(np.isfinite(solimp)):
        raise InputValueError("solref needs 2 finite numbers and solimp 5")
    kinds = {"point": "connect", "frame": "weld"}
    for lf in mech.loop_frames:
        if lf.kind not in kinds:
            raise InputValueError(f"{mech.name}: loop {lf.name!r} of kind {lf.kind!r} has no "
                                  "MuJoCo equality constraint (connect or weld)")
    model = mech.model
    world = _tree(mech)
    _merge_massless(world)

    root = etree.Element("mujoco", model=str(mech.name))
    etree.SubElement(root, "compiler", angle="radian", inertiafromgeom="false",
                     autolimits="true")
    opt = etree.SubElement(root, "option", timestep=_fmt(timestep), integrator="RK4",
                           gravity=_fmt(model.gravity.linear))
    etree.SubElement(opt, "flag", contact="disable")
    wb = etree.SubElement(root, "worldbody")
    for s_name, M in world.sites:
        etree.SubElement(wb, "site", name=s_name, pos=_fmt(M.translation),
                         quat=_fmt(_quat_wxyz(M.rotation)))
    arm = dict(zip(mech.actuated_joints, mech.drive_armature, strict=True))
    dmp = dict(zip(mech.actuated_joints, mech.drive_damping, strict=True))
    fc = dict(zip(mech.actuated_joints, mech.drive_friction.coulomb, strict=True))

    def emit(parent_el: Any, b: _Body) -> None:
        el = etree.SubElement(parent_el, "body", name=b.name, pos=_fmt(b.placement.translation),
                              quat=_fmt(_quat_wxyz(b.placement.rotation)))
        inertia = b.inertia
        if inertia.mass > 0:
            Ic = inertia.inertia
            etree.SubElement(el, "inertial", pos=_fmt(inertia.lever), mass=_fmt(inertia.mass),
                             fullinertia=_fmt([Ic[0, 0], Ic[1, 1], Ic[2, 2],
                                               Ic[0, 1], Ic[0, 2], Ic[1, 2]]))
        for jt in b.joints:
            attrs = dict(name=jt.name, type=jt.kind, pos=_fmt(jt.anchor))
            if jt.kind != "ball":
                attrs["axis"] = _fmt(jt.axis)
                iq = model.idx_qs[jt.pin_id]
                lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
                if joint_limits and model.nqs[jt.pin_id] == 1 and np.isfinite(lo) and np.isfinite(hi) and lo < hi:
                    attrs["range"] = _fmt([lo, hi])
            if jt.name in arm:
                attrs["armature"] = _fmt(arm[jt.name])
                attrs["damping"] = _fmt(dmp[jt.name])
                if fc[jt.name] > 0:
                    attrs["frictionloss"] = _fmt(fc[jt.name])
            etree.SubElement(el, "joint", **attrs)
        for s_name, M in b.sites:
            etree.SubElement(el, "site", name=s_name, pos=_fmt(M.translation),
                             quat=_fmt(_quat_wxyz(M.rotation)))
        for c in b.children:
            emit(el, c)

    for c in world.children:
        emit(wb, c)
    if mech.loop_frames:
        eq = etree.SubElement(root, "equality")
        for lf in mech.loop_frames:
            etree.SubElement(eq, kinds[lf.kind], name=lf.name, site1=f"{lf.name}__pred",
                             site2=f"{lf.name}__succ", solref=_fmt(solref), solimp=_fmt(solimp))
    act = etree.SubElement(root, "actuator")
    for j, jid in zip(mech.actuated_joints, mech.idx_a, strict=True):
        effort = model.effortLimit[jid]
        attrs = dict(name=j, joint=j, gear="1")
        if np.isfinite(effort) and effort > 0:
            attrs["ctrlrange"] = _fmt([-effort, effort])
        etree.SubElement(act, "motor", **attrs)
    kf = etree.SubElement(root, "keyframe")
    etree.SubElement(kf, "key", name="assembled", qpos=_fmt(qpos_from_q(mech, mech.neutral)))
    return etree.tostring(root, pretty_print=True, encoding="unicode")


def write_mjcf(mech: Mechanism, path: str | Path, **options: Any) -> Path:
    """Write :func:`to_mjcf` of ``mech`` to ``path``.

    Parameters
    ----------
    mech : Mechanism
        The mechanism to write.
    path : str or Path
        The MJCF file; its folder is created if absent.
    **options
        Keyword options of :func:`to_mjcf` (``timestep``, ``solref``,
        ``solimp``, ``joint_limits``).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    InputValueError
        The file cannot be written, or an option is bad (:func:`to_mjcf`).
    UnsupportedJointError
        As for :func:`to_mjcf`.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(to_mjcf(mech, **options))
    except OSError as exc:
        raise InputValueError(f"cannot write {path}: {exc.strerror}") from None
    return path
