"""Reading a closed-chain mechanism description: URDF tree + loop closures.

A mechanism is described once, in files:

* the kinematic **tree** as plain URDF (read by Pinocchio's
  ``buildModelFromXML``; yourdfpy validates it first);
* the **loop closures** either as URDF+-style ``<loop>`` elements inside
  ``<robot>`` (Chignoli, Slotine, Wensing, Kim, arXiv 2411.19753)::

      <loop name="wrist_2" type="revolute">
        <predecessor link="link_2"><origin xyz="0.14 0 0"/></predecessor>
        <successor link="platform"><origin xyz="0.05 0 0"/></successor>
        <axis xyz="0 0 1"/>
      </loop>

  or in the Extended-URDF YAML side file of Gepetto's
  example-parallel-robots (Batto et al., arXiv 2504.04767)::

      closed_loop: [[tip_1, tip_2]]   # pairs of frame names (links, joints, fixed joints)
      type: [3d]                      # 3d = point anchor, 6d = frame anchor
      name_mot: [motor_1, motor_2]    # actuated joints
      joint_name: [ball_1, cardan_1]  # optional: tree joints whose type changes ...
      joint_type: [SPHERICAL, UJOINT_XY]   # ... to SPHERICAL, UJOINT_<ab> or FIXED
      q0: {motor_1: 0.3}              # optional prr-dyn key: assembly start (rad | m)
      allow_outside_limits: false     # optional prr-dyn key: accept an assembly outside the limits

* the **actuated joints** as standard ``<transmission>`` elements (the
  ros_control convention) or ``name_mot`` in the YAML file; a transmission
  may describe its drive (:class:`~prr_dyn.model.drives.Drive`: reduction,
  motor inertia, damping and friction, reflected onto the joint as
  armature, viscous damping and Coulomb friction);
* the **drive friction**: a joint's ``<dynamics damping friction>`` and the
  prr-dyn element ``<friction joint=... static=... stribeck_velocity=...
  smoothing=.../>`` (:mod:`prr_dyn.model.drives`, docs/plant.md);
* optionally the **task frame** as ``<task frame="..." coordinates="x y rz"/>``
  (a prr-dyn element; urdfdom and yourdfpy ignore it).

XML is parsed with lxml with entity resolution, DTD loading and network
access off; a document that declares a DOCTYPE with entities is refused
(:class:`~prr_dyn.errors.UnsafeXMLError`), so nothing external is ever read.
Before yourdfpy and Pinocchio see the tree, :mod:`prr_dyn.model.validation`
checks it and names the offending link or joint. This module only reads
files; :mod:`prr_dyn.model.mechanism` turns a :class:`Description` into
Pinocchio objects.
"""
from __future__ import annotations

import hashlib
import io
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from lxml import etree

from prr_dyn.errors import InertiaError, LoopDefinitionError, ModelFileError, UnsafeXMLError
from prr_dyn.model.drives import Drive, read_joint_friction, read_transmissions
from prr_dyn.model.validation import validate_urdf

__all__ = ["Anchor", "LoopClosure", "Description", "Drive", "LinkInertial", "LOOP_KINDS",
           "TASK_COORDINATES", "parse_xml_safely", "rpy_to_matrix", "frame_names", "read_loops",
           "read_transmissions", "read_task", "read_inertials", "unbounded_joints",
           "read_description"]

#: Loop joint types of URDF+ and the closure they impose. A revolute,
#: cylindrical-free or spherical cut joint makes two points coincide
#: ("point"); a fixed cut makes two frames coincide ("frame").
LOOP_KINDS = {"revolute": "point", "continuous": "point", "spherical": "point",
              "ball": "point", "fixed": "frame", "3d": "point", "6d": "frame"}

TASK_COORDINATES = ("x", "y", "z", "rx", "ry", "rz")



@dataclass(frozen=True)
class Anchor:
    """One side of a loop closure: a link (or frame) name and a placement
    (rotation matrix R, translation p in metres) in that link's frame."""
    frame: str
    rotation: np.ndarray
    translation: np.ndarray


@dataclass(frozen=True)
class LoopClosure:
    """A cut joint: ``kind`` is "point" (the two anchor origins coincide:
    revolute/spherical cut) or "frame" (the two anchor frames coincide)."""
    name: str
    kind: str
    predecessor: Anchor
    successor: Anchor
    axis: np.ndarray | None = None


@dataclass(frozen=True)
class Description:
    """Everything read from the files, before any Pinocchio object exists."""
    urdf_xml: str
    source: str
    loops: tuple[LoopClosure, ...]
    actuated: tuple[str, ...]
    task_frame: str | None = None
    task_coordinates: tuple[str, ...] | None = None
    drives: dict = field(default_factory=dict)
    inertials: dict = field(default_factory=dict)
    #: joint name → :class:`~prr_dyn.model.drives.JointFriction` (``<dynamics>``, ``<friction>``)
    joint_friction: dict = field(default_factory=dict)
    #: (joint name, new type) from the YAML ``joint_name``/``joint_type``
    #: (:mod:`prr_dyn.model.side_file`; applied by :mod:`prr_dyn.model.build`)
    joint_types: tuple = ()
    #: joints whose ``<limit>`` has no lower/upper: unbounded
    unbounded_joints: tuple = ()
    #: assembly start: joint name → value(s) (YAML key ``q0``), or None
    q0: dict | None = None
    #: accept an assembly outside the joints' limits (YAML key ``allow_outside_limits``)
    allow_outside_limits: bool = False
    #: remarks made while reading (entries ignored, with the reason)
    notes: tuple = ()


_PARSER = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False,
                          dtd_validation=False, huge_tree=False, remove_comments=True)


def parse_xml_safely(text: str | bytes, source: str) -> etree._Element:
    """Parse XML with external entities, DTDs and network access disabled.

    Raises :class:`UnsafeXMLError` if the document has a DOCTYPE declaring
    entities, :class:`ModelFileError` if it is not well-formed XML.
    """
    if isinstance(text, str):
        text = text.encode("utf-8")
    prolog = text.split(b"<robot", 1)[0].lower()       # a DOCTYPE can only precede the root
    if b"<!doctype" in prolog or b"<!entity" in prolog:
        raise UnsafeXMLError(f"{source}: a DOCTYPE/ENTITY declaration is not allowed in a model "
                             "file (entities are never resolved)")
    try:
        root = etree.fromstring(text, _PARSER)
    except etree.XMLSyntaxError as exc:
        raise ModelFileError(f"{source}: malformed XML: {exc}") from None
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None or docinfo.externalDTD is not None:
        raise UnsafeXMLError(f"{source}: a DOCTYPE declaration is not allowed in a model file "
                             "(entities are never resolved)")
    for node in root.iter():
        if isinstance(node, etree._Entity):
            raise UnsafeXMLError(f"{source}: entity reference &{node.name}; is not allowed")
    return root


def _floats(text: str | None, n: int, what: str, source: str) -> np.ndarray:
    if text is None:
        return np.zeros(n)
    try:
        values = np.array([float(s) for s in text.split()])
    except ValueError:
        raise ModelFileError(f"{source}: {what}={text!r} is not {n} numbers") from None
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise ModelFileError(f"{source}: {what}={text!r} is not {n} finite numbers")
    return values


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw (rad) to a rotation matrix, R = Rz Ry Rx."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _origin(elem, source: str) -> tuple[np.ndarray, np.ndarray]:
    origin = elem.find("origin")
    if origin is None:
        return np.eye(3), np.zeros(3)
    xyz = _floats(origin.get("xyz"), 3, "origin xyz", source)
    rpy = _floats(origin.get("rpy"), 3, "origin rpy", source)
    return rpy_to_matrix(rpy), xyz


def frame_names(robot: etree._Element) -> set[str]:
    """Names Pinocchio makes frames of: every link and every joint (movable
    joints give JOINT frames, fixed joints FIXED_JOINT frames)."""
    return {e.get("name") for e in robot.findall("link") + robot.findall("joint") if e.get("name")}


def read_loops(robot: etree._Element, link_names: set[str], source: str) -> tuple[LoopClosure, ...]:
    """Read URDF+ ``<loop>`` elements (see module docstring); ``link_names``
    are the names an anchor may use (:func:`frame_names`)."""
    loops = []
    for elem in robot.findall("loop"):
        name = elem.get("name")
        kind = LOOP_KINDS.get((elem.get("type") or "").lower())
        if not name:
            raise LoopDefinitionError(f"{source}: a <loop> has no name")
        if kind is None:
            raise LoopDefinitionError(f"{source}: loop {name!r} has type {elem.get('type')!r}; "
                                      f"expected one of {sorted(LOOP_KINDS)}")
        anchors = []
        for role in ("predecessor", "successor"):
            side = elem.find(role)
            if side is None or not side.get("link"):
                raise LoopDefinitionError(f"{source}: loop {name!r} lacks <{role} link=...>")
            if side.get("link") not in link_names:
                raise LoopDefinitionError(f"{source}: loop {name!r} names unknown link "
                                          f"{side.get('link')!r} as its {role} (no link or "
                                          "joint of that name)")
            rotation, translation = _origin(side, source)
            anchors.append(Anchor(side.get("link"), rotation, translation))
        axis_elem = elem.find("axis")
        axis = _floats(axis_elem.get("xyz"), 3, "loop axis", source) if axis_elem is not None else None
        loops.append(LoopClosure(name, kind, anchors[0], anchors[1], axis))
    names = [lp.name for lp in loops]
    if len(set(names)) != len(names):
        raise LoopDefinitionError(f"{source}: duplicate loop names {names}")
    return tuple(loops)


def read_task(robot: etree._Element, source: str):
    task = robot.find("task")
    if task is None:
        return None, None
    coords = tuple((task.get("coordinates") or "").split()) or None
    if coords is not None:
        bad = [c for c in coords if c not in TASK_COORDINATES]
        if bad:
            raise ModelFileError(f"{source}: <task coordinates> {bad} not in {TASK_COORDINATES}")
    return task.get("frame"), coords


@dataclass(frozen=True)
class LinkInertial:
    """A link's ``<inertial>``: mass (kg), centre of mass c (m) and rotation
    R of the inertial frame in the link frame, rotational inertia I about c
    in that frame (kg·m²)."""
    mass: float
    com: np.ndarray
    rotation: np.ndarray
    inertia: np.ndarray


def read_inertials(robot: etree._Element, source: str) -> dict:
    """link name → :class:`LinkInertial` for every link with an ``<inertial>``;
    non-physical data (mass < 0, rotational inertia not positive
    semidefinite or violating the triangle inequality) raise
    :class:`InertiaError`."""
    out = {}
    for link in robot.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.get("name")
        mass_elem, inertia_elem = inertial.find("mass"), inertial.find("inertia")
        mass = float(_floats(mass_elem.get("value") if mass_elem is not None else "0", 1,
                             f"link {name!r} mass", source)[0])
        if mass < 0:
            raise InertiaError(f"{source}: link {name!r} has negative mass {mass} kg")
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        ixx, ixy, ixz, iyy, iyz, izz = (
            float(_floats(inertia_elem.get(k, "0") if inertia_elem is not None else "0", 1,
                          f"link {name!r} {k}", source)[0]) for k in keys)
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        eig = np.linalg.eigvalsh(inertia)
        scale = max(abs(eig).max(), 1e-300)
        # 1e-12 relative: tolerance of the 6-8 digit decimals a URDF carries
        if eig[0] < -1e-12 * scale or eig[0] + eig[1] < eig[2] - 1e-12 * scale:
            raise InertiaError(f"{source}: link {name!r} has non-physical rotational inertia "
                               f"(principal moments {eig.tolist()} kg m^2 must be >= 0 and "
                               "satisfy the triangle inequality)")
        rotation, com = _origin(inertial, source)
        out[name] = LinkInertial(mass, com, rotation, inertia)
    return out


def unbounded_joints(robot: etree._Element) -> tuple[str, ...]:
    """Joints whose ``<limit>`` gives neither ``lower`` nor ``upper``: urdfdom
    and Pinocchio accept them (bounds read as 0); prr-dyn reads them as
    unbounded."""
    return tuple(j.get("name") for j in robot.findall("joint")
                 if j.find("limit") is not None and j.find("limit").get("lower") is None
                 and j.find("limit").get("upper") is None)


def _validate_with_yourdfpy(xml: bytes, source: str, robot: etree._Element) -> None:
    """Schema-level validation of the tree (links, joints, inertials) by
    yourdfpy, without meshes (geometry is never read). A ``<limit>`` without
    lower/upper is accepted (:func:`unbounded_joints`); any other finding
    is reported with yourdfpy's reason.

    yourdfpy pulls in trimesh and scipy (over a second to import), so a pass
    is remembered in the cache (:mod:`prr_dyn.cache`) under the hash of the
    XML and the yourdfpy version: the same file is validated once."""
    from importlib import metadata

    from prr_dyn import cache

    for joint in robot.findall("joint"):
        limit = joint.find("limit")
        if limit is not None and (limit.get("lower") is None) != (limit.get("upper") is None):
            raise ModelFileError(f"{source}: joint {joint.get('name')!r}: <limit> gives only one of "
                                 "lower/upper (give both, or neither for an unbounded joint)")
    try:
        marker = cache.cache_dir() / "urdf_valid" / cache.key(xml=hashlib.sha256(xml).hexdigest(),
                                                              yourdfpy=metadata.version("yourdfpy"))
    except metadata.PackageNotFoundError:
        marker = None
    if marker is not None and marker.is_file():
        return
    import yourdfpy  # imported lazily: it pulls in trimesh

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            urdf = yourdfpy.URDF.load(io.BytesIO(xml), build_scene_graph=False,
                                      load_meshes=False, load_collision_meshes=False)
    except Exception as exc:  # yourdfpy raises many kinds on bad trees
        raise ModelFileError(f"{source}: not a valid URDF tree: {exc}") from None
    findings = []
    urdf.validate(lambda errors: findings.extend(errors) or True)
    unbounded_limit = ("missing attribute 'upper'", "missing attribute 'lower'")
    bad = sorted({str(getattr(e, "message", e)) for e in findings
                  if not any(u in str(getattr(e, "message", e)) for u in unbounded_limit)})
    if bad:
        raise ModelFileError(f"{source}: not a valid URDF tree: {'; '.join(bad)}")
    if marker is not None:
        try:
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.touch()
        except OSError:                    # a cache that cannot be written: validate next time
            pass


def read_description(urdf_path: str | Path, yaml_path: str | Path | None = None) -> Description:
    """Read a URDF (+ optional YAML side file) into a :class:`Description`.

    With a YAML side file, its ``closed_loop``/``type``/``name_mot`` replace
    any ``<loop>``/``<transmission>`` of the URDF.
    """
    path = Path(urdf_path)
    source = str(path)
    try:
        xml = path.read_bytes()
    except FileNotFoundError:
        raise ModelFileError(f"{source}: no such model file") from None
    except OSError as exc:
        raise ModelFileError(f"{source}: cannot read: {exc.strerror}") from None
    robot = parse_xml_safely(xml, source)
    if robot.tag != "robot":
        raise ModelFileError(f"{source}: root element is <{robot.tag}>, not <robot>")
    validate_urdf(robot, source)
    _validate_with_yourdfpy(xml, source, robot)
    inertials = read_inertials(robot, source)
    names = frame_names(robot)
    task_frame, task_coordinates = read_task(robot, source)
    _, drives = read_transmissions(robot, source)
    extra = {"joint_types": (), "q0": None, "allow_outside_limits": False, "notes": ()}
    if yaml_path is not None:
        movable = {j.get("name") for j in robot.findall("joint") if j.get("type") != "fixed"}
        from prr_dyn.model.side_file import read_yaml_side_file
        extra = read_yaml_side_file(Path(yaml_path), names, movable)
        loops, actuated = extra.pop("loops"), extra.pop("actuated")
        source = f"{source} + {yaml_path}"
    else:
        loops = read_loops(robot, names, source)
        actuated, _ = read_transmissions(robot, source)
    return Description(urdf_xml=etree.tostring(robot, encoding="unicode"), source=source,
                       loops=loops, actuated=actuated, task_frame=task_frame,
                       task_coordinates=task_coordinates, drives=drives, inertials=inertials,
                       joint_friction=read_joint_friction(robot, source),
                       unbounded_joints=unbounded_joints(robot), **extra)
