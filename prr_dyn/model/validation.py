"""Load-time validation that names the offending element.

Two groups of checks, each a small function:

* on the URDF document, before yourdfpy or Pinocchio see it
  (:func:`validate_urdf`): the links and joints form one tree (every name
  present and unique, every parent/child link known, one parent per link,
  one root, no cycle: :class:`~prr_dyn.errors.TreeError`); every joint has
  a URDF type, a direction as axis, and finite, consistent limits and
  dynamics (:class:`~prr_dyn.errors.JointDefinitionError`); every number
  of the elements Pinocchio reads is finite (origins, axes, limits,
  dynamics, inertials, geometry) and every drive's reflected inertia is in
  floating-point range (:class:`~prr_dyn.errors.ModelFileError`).
  Without these, urdfdom reports only "not a valid URDF model" (and prints
  its reason on stderr), and a zero axis surfaces later as a singular H;
* on the built :class:`~prr_dyn.model.mechanism.Mechanism`
  (:func:`check_inertia`): the mechanism has mass, and the inertia matrix
  in actuated coordinates H = TᵀMT (2.8) is positive definite at the
  neutral configuration (:class:`~prr_dyn.errors.MasslessMotionError`)
  and finite and within floating-point range (:class:`~prr_dyn.errors.InertiaError`
  naming the largest inertia and the largest joint offset).

Nothing here rejects what Pinocchio accepts and prr-dyn can use (e.g. a
``<limit>`` without ``lower``/``upper``: unbounded), except data with no
physical meaning (a zero axis, lower > upper, negative velocity or effort
limit, negative damping or friction, a massless mechanism).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from prr_dyn.errors import InertiaError, JointDefinitionError, MasslessMotionError, ModelFileError, TreeError

#: Joint types of the URDF specification (urdfdom refuses any other).
URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")

#: Joint types for which URDF requires ``<limit effort=... velocity=...>``.
LIMITED_TYPES = ("revolute", "prismatic")

#: Numbers urdfdom/Pinocchio read: element tag → {attribute: count}.
NUMERIC_ATTRIBUTES = {
    "origin": {"xyz": 3, "rpy": 3}, "axis": {"xyz": 3},
    "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "dynamics": {"damping": 1, "friction": 1}, "mass": {"value": 1},
    "inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
    "safety_controller": {k: 1 for k in ("soft_lower_limit", "soft_upper_limit", "k_position",
                                         "k_velocity")},
    "calibration": {"rising": 1, "falling": 1}, "mimic": {"multiplier": 1, "offset": 1},
    "box": {"size": 3}, "cylinder": {"radius": 1, "length": 1}, "sphere": {"radius": 1},
    "mesh": {"scale": 3},
}

#: An axis whose squared norm (as urdfdom computes it before normalizing) is
#: below this is not a direction: URDF axes are unit vectors written with
#: 6 or more digits, and normalizing a norm-1e-6 vector amplifies the
#: written digits' error a million times.
MIN_AXIS_NORM_SQUARED = 1e-12

#: H at the neutral configuration, homogenized to kg·m² (prismatic rows and
#: columns times the characteristic length L), is numerically singular when
#: λ_min ≤ this × λ_max: solving H q̈ = τ then keeps fewer than 4 of the 16
#: digits of q̈ (the forward dynamics residual threshold of ``prr-dyn check``
#: is 1e-9).
H_RELATIVE_EIGENVALUE = 1e-12


#: Largest entry of the homogenized H (kg·m²) accepted at load: the
#: dynamics and its checks form squared norms of H, C and τ, which overflow
#: beyond sqrt(max float64) ≈ 1.3e154; 1e150 leaves room for sums over
#: up to 100 coordinates. (A real mechanism is below 1e10.)
H_MAX = 1e150


# -- the URDF document ----------------------------------------------------------
def validate_urdf(robot, source: str) -> None:
    """All document checks of the module docstring, in order: tree, numbers, joints."""
    check_tree(robot, source)
    check_numbers(robot, source)
    for joint in robot.findall("joint"):
        check_joint(joint, source)
    for transmission in robot.findall("transmission"):
        check_drive_range(transmission, source)


def owner(elem) -> str:
    """The nearest named ancestor (or the element itself), e.g. "joint 'elbow_1' <axis>"."""
    path, node = [], elem
    while node is not None and node.get("name") is None and node.getparent() is not None:
        path.append(node.tag)
        node = node.getparent()
    head = f"{node.tag} {node.get('name')!r}" if node is not None and node.get("name") else "<robot>"
    return head + "".join(f" <{tag}>" for tag in reversed(path))


def parse_numbers(elem, attribute: str, count: int, source: str) -> np.ndarray | None:
    """``count`` finite numbers of ``elem``'s ``attribute`` (None if absent);
    :class:`ModelFileError` naming the element otherwise."""
    text = elem.get(attribute)
    if text is None:
        return None
    try:
        values = np.array([float(s) for s in text.split()])
    except ValueError:
        values = None
    if values is None or values.shape != (count,) or not np.all(np.isfinite(values)):
        raise ModelFileError(f"{source}: {owner(elem)} {attribute}={text!r} is not "
                             f"{count} finite number{'s' if count > 1 else ''}")
    return values


def check_numbers(robot, source: str) -> None:
    """Every attribute of :data:`NUMERIC_ATTRIBUTES` inside a ``<link>``,
    ``<joint>`` or ``<loop>`` holds finite numbers (extension blocks such
    as ``<gazebo>`` are not read by Pinocchio and are left alone)."""
    for top in robot:
        if top.tag not in ("link", "joint", "loop"):
            continue
        for elem in top.iter(*NUMERIC_ATTRIBUTES):
            for attribute, count in NUMERIC_ATTRIBUTES[elem.tag].items():
                parse_numbers(elem, attribute, count, source)


def _named(elements, kind: str, source: str) -> list:
    names = []
    for k, elem in enumerate(elements):
        if not elem.get("name"):
            ends = [f"{role} link {e.get('link')!r}" for role in ("parent", "child")
                    if (e := elem.find(role)) is not None and e.get("link")]
            raise TreeError(f"{source}: <{kind}> number {k + 1} in document order"
                            f"{' (' + ', '.join(ends) + ')' if ends else ''} has no name")
        names.append(elem.get("name"))
    seen = set()
    for name in names:
        if name in seen:
            raise TreeError(f"{source}: {kind} name {name!r} is used by {names.count(name)} "
                            f"<{kind}> elements")
        seen.add(name)
    return names


def _end(joint, role: str, links: set, source: str) -> str:
    elem = joint.find(role)
    if elem is None or not elem.get("link"):
        raise TreeError(f"{source}: joint {joint.get('name')!r} has no <{role} link=...>")
    if elem.get("link") not in links:
        raise TreeError(f"{source}: joint {joint.get('name')!r} names unknown {role} link "
                        f"{elem.get('link')!r}")
    return elem.get("link")


def check_tree(robot, source: str) -> None:
    """Links and joints form one tree (see :class:`~prr_dyn.errors.TreeError`)."""
    links = set(_named(robot.findall("link"), "link", source))
    joints = robot.findall("joint")
    _named(joints, "joint", source)
    parent_of, children = {}, {}
    for joint in joints:
        parent, child = _end(joint, "parent", links, source), _end(joint, "child", links, source)
        name = joint.get("name")
        if parent == child:
            raise TreeError(f"{source}: joint {name!r} has link {parent!r} as both parent and child")
        if child in parent_of:
            raise TreeError(f"{source}: link {child!r} is the child of two joints, "
                            f"{parent_of[child][0]!r} and {name!r}")
        parent_of[child] = (name, parent)
        children.setdefault(parent, []).append(child)
    roots = sorted(links - set(parent_of))
    if len(roots) != 1:
        what = "no link is" if not roots else f"links {roots} are"
        raise TreeError(f"{source}: {what} without a parent joint; a URDF tree has exactly one root")
    reached, todo = set(), [roots[0]]
    while todo:
        link = todo.pop()
        reached.add(link)
        todo += children.get(link, [])
    if reached != links:
        raise TreeError(f"{source}: links {sorted(links - reached)} form a cycle (not reachable "
                        f"from the root link {roots[0]!r})")


def check_joint(joint, source: str) -> None:
    """Type, axis, limits and dynamics of one joint
    (see :class:`~prr_dyn.errors.JointDefinitionError`)."""
    name, kind = joint.get("name"), joint.get("type")
    if kind not in URDF_JOINT_TYPES:
        raise JointDefinitionError(f"{source}: joint {name!r} has type {kind!r}; URDF joint types "
                                   f"are {list(URDF_JOINT_TYPES)}")
    axis_elem = joint.find("axis")       # absent: URDF's default (1, 0, 0)
    if axis_elem is not None and axis_elem.get("xyz") is None and kind not in ("fixed", "floating"):
        raise JointDefinitionError(f"{source}: joint {name!r} has an <axis> without xyz "
                                   "(urdfdom then reads a zero axis)")
    axis = parse_numbers(axis_elem, "xyz", 3, source) if axis_elem is not None else None
    with np.errstate(over="ignore"):
        norm2 = float(axis @ axis) if axis is not None else 1.0
    if kind not in ("fixed", "floating") and not (np.isfinite(norm2) and norm2 >= MIN_AXIS_NORM_SQUARED):
        raise JointDefinitionError(f"{source}: joint {name!r} has axis xyz={axis_elem.get('xyz')!r}, "
                                   "which is not a direction (zero or out of range norm)")
    _check_limit(joint, name, kind, source)
    dynamics = joint.find("dynamics")
    for attribute in ("damping", "friction"):
        value = parse_numbers(dynamics, attribute, 1, source) if dynamics is not None else None
        if value is not None and value[0] < 0:
            raise JointDefinitionError(f"{source}: joint {name!r} has negative {attribute} "
                                       f"{value[0]:g} (it would inject energy)")


def _check_limit(joint, name: str, kind: str, source: str) -> None:
    limit = joint.find("limit")
    if kind in LIMITED_TYPES and (limit is None or limit.get("effort") is None
                                  or limit.get("velocity") is None):
        raise JointDefinitionError(f"{source}: joint {name!r} ({kind}) needs <limit effort=... "
                                   "velocity=...> (URDF requires them for revolute and prismatic joints)")
    if limit is None:
        return
    values = {a: parse_numbers(limit, a, 1, source) for a in ("lower", "upper", "effort", "velocity")}
    for attribute in ("effort", "velocity"):
        if values[attribute] is not None and values[attribute][0] < 0:
            raise JointDefinitionError(f"{source}: joint {name!r} has negative {attribute} limit "
                                       f"{values[attribute][0]:g}")
    lower, upper = values["lower"], values["upper"]
    if kind in LIMITED_TYPES and lower is not None and upper is not None and lower[0] > upper[0]:
        raise JointDefinitionError(f"{source}: joint {name!r} has lower limit {lower[0]:g} > "
                                   f"upper limit {upper[0]:g}")


def check_drive_range(transmission, source: str) -> None:
    """The drive reflected onto the joint, N²J_m (kg or kg·m²) and N²b_m,
    stays within :data:`H_MAX` (the numbers themselves are read, and
    refused if malformed, by ``read_transmissions``)."""
    actuator = transmission.find("actuator")
    values = {}
    for tag in ("mechanicalReduction", "motorInertia", "motorDamping"):
        elem = actuator.find(tag) if actuator is not None else None
        try:
            values[tag] = abs(float(elem.text))
        except (AttributeError, TypeError, ValueError):
            values[tag] = 0.0 if tag != "mechanicalReduction" else 1.0
    N = values["mechanicalReduction"]
    reflected = N * N * max(values["motorInertia"], values["motorDamping"])
    if not reflected <= H_MAX:
        raise ModelFileError(f"{source}: transmission {transmission.get('name')!r} reflects "
                             f"{reflected:.3g} (N^2 J_m or N^2 b_m) onto its joint, above {H_MAX:.0e}")


# -- the built mechanism ----------------------------------------------------------
def _links_of(model: pin.Model, joints) -> list:
    return [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint in joints]


def check_inertia(mech) -> None:
    """The mechanism has mass and H = TᵀMT (2.8) is positive definite at the
    neutral configuration (homogenized, :data:`H_RELATIVE_EIGENVALUE`).

    A massless link is fine as long as H stays positive definite. A
    mechanism whose every link has mass 0 kg is refused even if its
    rotational inertias make H positive definite: a body of zero mass has
    zero rotational inertia (I = ∫ρ(|r|²1 − rrᵀ)dV vanishes with the
    density), so such a file has lost its masses.
    """
    from prr_dyn.model import closure
    from prr_dyn.model.state import twist_shaping_matrix

    model, data = mech.model, mech.model.createData()
    masses = [model.inertias[j].mass for j in range(1, model.njoints)]
    if not any(m > 0 for m in masses):
        raise MasslessMotionError(f"{mech.name}: every link has mass 0 kg: a massless mechanism "
                                  "has no dynamics (links: "
                                  f"{_links_of(model, range(1, model.njoints))})")
    check_ranges(mech)
    q = mech.neutral
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    T = twist_shaping_matrix(mech, closure.jacobian(mech, data))
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    D = np.where(mech.revolute_v[mech.idx_a], 1.0, mech.characteristic_length)
    with np.errstate(over="ignore", invalid="ignore"):
        H = D[:, None] * (T.T @ M @ T) * D[None, :]
    if not (np.all(np.isfinite(H)) and np.abs(H).max() <= H_MAX):
        _raise_out_of_range(mech, model)
    eig, vec = np.linalg.eigh(0.5 * (H + H.T))
    if eig[0] > H_RELATIVE_EIGENVALUE * max(eig[-1], 0.0):
        return
    u = vec[:, 0]
    v = T @ (D * u)
    pin.forwardKinematics(model, data, q, v)
    scale = max(np.abs(v).max(), 1e-300)
    moved = [j for j in range(1, model.njoints) if np.abs(data.v[j].vector).max() > 1e-9 * scale]
    direction = {j: round(float(c), 3) for j, c in zip(mech.actuated_joints, u, strict=True) if abs(c) > 1e-6}
    what = (f"moves only links {_links_of(model, moved)}, whose mass and inertia for that motion "
            "are zero or negligible" if moved else "moves no link at all")
    raise MasslessMotionError(
        f"{mech.name}: the inertia matrix H in actuated coordinates (2.8) is singular at the neutral "
        f"configuration (homogenized eigenvalues {eig[0]:.3g} ... {eig[-1]:.3g} kg m^2, ratio <= "
        f"{H_RELATIVE_EIGENVALUE:g}): moving the actuated joints along {direction} {what}")


def _size(x) -> float:
    with np.errstate(invalid="ignore"):
        return float(np.nan_to_num(np.abs(np.asarray(x)), nan=np.inf).max())


def check_ranges(mech) -> None:
    """Every link's spatial inertia (kg, kg·m, kg·m²) within :data:`H_MAX`
    and every joint offset within its square root (m), so that the m·L²
    terms of the dynamics stay in floating-point range."""
    model = mech.model
    for j in range(1, model.njoints):
        with np.errstate(over="ignore", invalid="ignore"):
            inertia = _size(model.inertias[j].matrix())
        if not inertia <= H_MAX:
            raise InertiaError(f"{mech.name}: links {_links_of(model, [j])} have spatial inertia "
                               f"entries up to {inertia:.3g} (kg, kg m, kg m^2), above {H_MAX:.0e}")
        offset = _size(model.jointPlacements[j].translation)
        if not offset <= np.sqrt(H_MAX):
            raise ModelFileError(f"{mech.name}: joint {model.names[j]!r} is offset {offset:.3g} m from "
                                 f"its parent, above {np.sqrt(H_MAX):.0e} m")


def _raise_out_of_range(mech, model: pin.Model) -> None:
    """H is not finite or above :data:`H_MAX`: name the link with the largest
    spatial inertia entry and the joint with the largest offset, the two
    ways to make it so."""
    size = _size
    with np.errstate(over="ignore", invalid="ignore"):
        heavy = max(range(1, model.njoints), key=lambda j: size(model.inertias[j].matrix()))
        far = max(range(1, model.njoints), key=lambda j: size(model.jointPlacements[j].translation))
        raise InertiaError(
            f"{mech.name}: the inertia matrix H (2.8) at the neutral configuration is not finite or "
            f"above {H_MAX:.0e} kg m^2: "
            f"largest spatial inertia {size(model.inertias[heavy].matrix()):.3g} on links "
            f"{_links_of(model, [heavy])}, largest joint offset "
            f"{size(model.jointPlacements[far].translation):.3g} m at joint {model.names[far]!r}")
