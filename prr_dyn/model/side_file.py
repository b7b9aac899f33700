"""The Extended-URDF YAML side file of Gepetto's example-parallel-robots
(Batto et al., arXiv 2504.04767), read into the parts of a
:class:`~prr_dyn.model.description.Description` (see its module docstring
for the keys)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from prr_dyn.errors import LoopDefinitionError, ModelFileError
from prr_dyn.model.description import LOOP_KINDS, Anchor, LoopClosure
from prr_dyn.safe_yaml import read_yaml

#: YAML ``joint_type`` values: a ball joint (Pinocchio's spherical joint,
#: nq = 4, nv = 3), a universal joint of two revolutes about the named axes
#: of the joint frame, or a joint frozen at 0.
JOINT_TYPES = ("SPHERICAL", "FIXED") + tuple(f"UJOINT_{a}{b}" for a in "XYZ" for b in "XYZ" if a != b)


def read_yaml_side_file(path: Path, frame_names: set[str], joint_names: set[str] | None = None) -> dict:
    """Read the Extended-URDF YAML side file.

    Keys: ``closed_loop`` (pairs of frame names: links, joints or fixed
    joints, all Pinocchio frames; both anchors at the frames' origins),
    ``type`` (3d/6d per pair), ``name_mot`` (actuated joints), optionally
    ``joint_name``/``joint_type`` (:data:`JOINT_TYPES`) and ``q0`` (a
    mapping joint name → value, rad or m, where assembly starts) and
    ``allow_outside_limits`` (true: accept an assembly outside the joints'
    limits). Returns a dict with keys loops, actuated, joint_types, q0,
    allow_outside_limits, notes. A
    ``joint_name`` that names no joint of the tree is ignored, as the
    collection's own loader does, and noted.
    """
    source = str(path)
    data = read_yaml(path, ModelFileError, f"{source} (YAML side file)")
    if not isinstance(data, dict):
        raise ModelFileError(f"{source}: expected a mapping with closed_loop, type, name_mot")
    pairs = data.get("closed_loop") or []
    types = data.get("type") or []
    motors = data.get("name_mot") or []
    if not isinstance(pairs, list) or not isinstance(types, list) or len(types) != len(pairs):
        raise LoopDefinitionError(f"{source}: 'closed_loop' and 'type' must be lists of equal length")
    loops = []
    for k, (pair, kind) in enumerate(zip(pairs, types, strict=True)):
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2):
            raise LoopDefinitionError(f"{source}: closed_loop[{k}] is not a pair of frame names")
        kind = LOOP_KINDS.get(str(kind).lower())
        if kind is None or str(types[k]).lower() not in ("3d", "6d"):
            raise LoopDefinitionError(f"{source}: type[{k}]={types[k]!r}; expected '3d' or '6d'")
        for name in pair:
            if name not in frame_names:
                raise LoopDefinitionError(f"{source}: closed_loop[{k}] names unknown frame {name!r} "
                                          "(no link or joint of that name)")
        anchors = [Anchor(str(n), np.eye(3), np.zeros(3)) for n in pair]
        loops.append(LoopClosure(f"{pair[0]}__{pair[1]}", kind, anchors[0], anchors[1]))
    if not isinstance(motors, list) or not all(isinstance(m, str) for m in motors):
        raise ModelFileError(f"{source}: 'name_mot' must be a list of joint names")
    joint_types, notes = _read_joint_types(data, source, joint_names)
    q0 = data.get("q0")
    if q0 is not None and not (isinstance(q0, dict) and all(isinstance(k, str) for k in q0)):
        raise ModelFileError(f"{source}: 'q0' must be a mapping joint name -> value(s)")
    allow = data.get("allow_outside_limits", False)
    if not isinstance(allow, bool):
        raise ModelFileError(f"{source}: 'allow_outside_limits' must be true or false, got {allow!r}")
    return {"loops": tuple(loops), "actuated": tuple(motors), "joint_types": joint_types,
            "q0": q0, "allow_outside_limits": allow, "notes": notes}


def _read_joint_types(data: dict, source: str, joint_names: set[str] | None):
    names, types = data.get("joint_name") or [], data.get("joint_type") or []
    if not (isinstance(names, list) and isinstance(types, list) and len(names) == len(types)):
        raise ModelFileError(f"{source}: 'joint_name' and 'joint_type' must be lists of equal length")
    out, notes = [], []
    for k, (name, kind) in enumerate(zip(names, types, strict=True)):
        if str(kind).upper() not in JOINT_TYPES:
            raise ModelFileError(f"{source}: joint_type[{k}]={kind!r} (joint {name!r}); expected one "
                                 f"of {list(JOINT_TYPES)}")
        if joint_names is not None and name not in joint_names:
            notes.append(f"joint_name[{k}]={name!r} names no movable joint of the tree: ignored")
            continue
        out.append((str(name), str(kind).upper()))
    if len({n for n, _ in out}) != len(out):
        raise ModelFileError(f"{source}: 'joint_name' repeats a joint")
    return tuple(out), tuple(notes)
