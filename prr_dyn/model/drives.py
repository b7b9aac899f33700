"""The drives of the actuated joints, as the URDF declares them: transmission and friction.

A joint's drive comes from three places, all read here:

* its ``<transmission>`` (the ros_control convention): the reduction N
  (``<mechanicalReduction>``, motor rad per joint m or rad, e.g. 2π/lead for a
  ball screw) and the prr-dyn extensions inside ``<actuator>``: motor inertia
  ``<motorInertia>`` J_m (kg·m²), viscous ``<motorDamping>`` b_m (N·m·s/rad)
  and Coulomb ``<motorFriction>`` F_m (N·m) of the motor side (:class:`Drive`);
* the joint's own ``<dynamics damping="b_j" friction="F_j"/>`` (the URDF
  standard: viscous b_j in N·s/m | N·m·s/rad, Coulomb F_j in N | N·m);
* a top-level prr-dyn element for what URDF has no attribute for::

      <friction joint="slider_1" static="50" stribeck_velocity="0.01" smoothing="0.002"/>

  the joint's total break-away force F_s (N | N·m, default: its Coulomb
  force, i.e. no Stribeck dip), the Stribeck velocity v_s and the smoothing
  velocity ε (m/s | rad/s, defaults
  :attr:`~prr_dyn.model.friction.DriveFriction.DEFAULT_STRIBECK_VELOCITY`,
  :attr:`~prr_dyn.model.friction.DriveFriction.DEFAULT_SMOOTHING`); urdfdom,
  yourdfpy and Pinocchio ignore it.

Reflected onto the joint (:func:`drive_friction`), per actuated joint::

    b   = b_j + N² b_m          (viscous)
    F_c = F_j + N F_m            (Coulomb)

which, with F_s, v_s, ε, is the :class:`~prr_dyn.model.friction.DriveFriction`
of the mechanism. Pinocchio also reads ``<dynamics>`` into ``model.damping``
and ``model.friction``; prr-dyn never uses those fields (the friction acts
once, through the drive friction), and ``<dynamics>`` on a passive joint is
not simulated (a load note says so).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import JointDefinitionError, ModelFileError
from prr_dyn.model.friction import DriveFriction

__all__ = ["Drive", "JointFriction", "read_transmissions", "read_joint_friction", "drive_friction",
           "passive_friction_notes"]

#: Attributes of the ``<friction>`` element and whether they must be > 0 (else ≥ 0).
FRICTION_ATTRIBUTES = {"static": False, "stribeck_velocity": True, "smoothing": True}


@dataclass(frozen=True)
class Drive:
    """A joint's drive, from its ``<transmission>`` (module docstring):
    reduction N, motor inertia J_m (kg·m²), viscous damping b_m
    (N·m·s/rad) and Coulomb friction F_m (N·m) of the motor. Reflected onto
    the joint: armature N²J_m, damping N²b_m, Coulomb force N F_m."""
    reduction: float = 1.0
    motor_inertia: float = 0.0
    motor_damping: float = 0.0
    motor_friction: float = 0.0

    @property
    def armature(self) -> float:
        return self.reduction ** 2 * self.motor_inertia

    @property
    def damping(self) -> float:
        return self.reduction ** 2 * self.motor_damping

    @property
    def coulomb(self) -> float:
        return abs(self.reduction) * self.motor_friction


@dataclass(frozen=True)
class JointFriction:
    """What a joint declares of its friction: ``damping`` b_j and ``friction``
    F_j of its ``<dynamics>`` (0 if absent), and of the ``<friction>``
    element ``static`` F_s, ``stribeck_velocity`` v_s and ``smoothing`` ε
    (None if not given: the defaults of :func:`drive_friction`)."""
    damping: float = 0.0
    friction: float = 0.0
    static: float | None = None
    stribeck_velocity: float | None = None
    smoothing: float | None = None


def _number(text, what: str, source: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ModelFileError(f"{source}: {what}={text!r} is not a number") from None
    if not np.isfinite(value):
        raise ModelFileError(f"{source}: {what}={text!r} is not a finite number")
    return value


def read_transmissions(robot, source: str = "") -> tuple[tuple[str, ...], dict]:
    """Actuated joints (the ``<joint name=...>`` of each ``<transmission>``,
    in order) and their :class:`Drive` s. A negative motor inertia, damping
    or friction is a :class:`~prr_dyn.errors.ModelFileError` naming the
    transmission."""
    joints, drives = [], {}
    tags = (("mechanicalReduction", "reduction"), ("motorInertia", "motor_inertia"),
            ("motorDamping", "motor_damping"), ("motorFriction", "motor_friction"))
    for trans in robot.findall("transmission"):
        actuator = trans.find("actuator")
        values = {}
        for tag, key in tags:
            elem = actuator.find(tag) if actuator is not None else None
            if elem is not None and elem.text is not None:
                values[key] = _number(elem.text.strip(), f"transmission {trans.get('name')!r} <{tag}>",
                                      source)
        for tag, key in tags[1:]:
            if values.get(key, 0.0) < 0:
                raise ModelFileError(f"{source}: transmission {trans.get('name')!r} has a negative "
                                     f"<{tag}> {values[key]:g}")
        for joint in trans.findall("joint"):
            if joint.get("name"):
                joints.append(joint.get("name"))
                drives[joint.get("name")] = Drive(**values)
    return tuple(joints), drives


def read_joint_friction(robot, source: str) -> dict:
    """joint name → :class:`JointFriction` for every joint with a
    ``<dynamics>`` or a ``<friction joint=...>`` element. ``<dynamics>``
    values were checked by :mod:`prr_dyn.model.validation` (finite, ≥ 0);
    a ``<friction>`` without ``joint``, naming no joint, repeated, or with
    a value that is not a finite number ≥ 0 (v_s and ε: > 0) is a
    :class:`~prr_dyn.errors.JointDefinitionError` naming the joint."""
    joints = {j.get("name"): j for j in robot.findall("joint")}
    out = {}
    for name, joint in joints.items():
        dyn = joint.find("dynamics")
        if dyn is not None:
            out[name] = JointFriction(
                *(_number(dyn.get(a, "0"), f"joint {name!r} <dynamics {a}>", source)
                  for a in ("damping", "friction")))
    seen = set()
    for elem in robot.findall("friction"):
        name = elem.get("joint")
        if not name:
            raise JointDefinitionError(f"{source}: a <friction> element has no joint attribute")
        if name not in joints:
            raise JointDefinitionError(f"{source}: <friction joint={name!r}> names no joint "
                                       f"(joints: {sorted(joints)})")
        if name in seen:
            raise JointDefinitionError(f"{source}: joint {name!r} has more than one <friction>")
        seen.add(name)
        unknown = sorted(set(elem.attrib) - set(FRICTION_ATTRIBUTES) - {"joint"})
        if unknown:
            raise JointDefinitionError(f"{source}: <friction joint={name!r}> has unknown attributes "
                                       f"{unknown} (known: {sorted(FRICTION_ATTRIBUTES)}; viscous "
                                       "and Coulomb friction go in the joint's <dynamics>)")
        values = {}
        for attr, strict in FRICTION_ATTRIBUTES.items():
            if elem.get(attr) is None:
                continue
            v = _number(elem.get(attr), f"<friction joint={name!r}> {attr}", source)
            if v < 0 or (strict and v == 0):
                raise JointDefinitionError(f"{source}: joint {name!r} has friction {attr} {v:g}; it "
                                           f"must be {'> 0' if strict else '>= 0'}")
            values[attr] = v
        base = out.get(name, JointFriction())
        out[name] = JointFriction(base.damping, base.friction, **values)
    return out


def drive_friction(description, actuated, mechanism: str = "") -> DriveFriction:
    """The :class:`~prr_dyn.model.friction.DriveFriction` of the ``actuated``
    joints (names, in order): b = b_j + N²b_m, F_c = F_j + N F_m (module
    docstring), F_s, v_s, ε as declared. A ``<friction>`` element on a
    joint that is not actuated is a :class:`~prr_dyn.errors.JointDefinitionError`
    (only the drives' friction is simulated)."""
    declared = description.joint_friction
    drives = description.drives
    for name, jf in declared.items():
        extension = (jf.static, jf.stribeck_velocity, jf.smoothing) != (None, None, None)
        if extension and name not in actuated:
            raise JointDefinitionError(f"{mechanism}: <friction joint={name!r}>: {name!r} is not an "
                                       f"actuated joint (actuated: {list(actuated)}); friction is "
                                       "simulated on the actuated drives only")
    n = len(actuated)
    jf = [declared.get(j, JointFriction()) for j in actuated]
    dr = [drives.get(j, Drive()) for j in actuated]
    viscous = np.array([f.damping + d.damping for f, d in zip(jf, dr, strict=True)], float)
    coulomb = np.array([f.friction + d.coulomb for f, d in zip(jf, dr, strict=True)], float)
    static = np.array([c if f.static is None else f.static for f, c in zip(jf, coulomb, strict=True)], float)
    vs = np.array([DriveFriction.DEFAULT_STRIBECK_VELOCITY if f.stribeck_velocity is None
                   else f.stribeck_velocity for f in jf], float)
    eps = np.array([DriveFriction.DEFAULT_SMOOTHING if f.smoothing is None else f.smoothing
                    for f in jf], float)
    return DriveFriction.make(n, viscous, coulomb, static, vs, eps, joints=list(actuated))


def passive_friction_notes(description, actuated) -> tuple[str, ...]:
    """Load notes for passive joints whose ``<dynamics>`` declares friction
    (it is not simulated)."""
    return tuple(f"joint {name!r}: <dynamics> damping {jf.damping:g} / friction {jf.friction:g} of a "
                 "passive joint is not simulated (only the actuated drives' friction is)"
                 for name, jf in description.joint_friction.items()
                 if name not in actuated and (jf.damping or jf.friction))
