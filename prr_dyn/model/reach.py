"""Loops that cannot close in any configuration: a proof from distances.

Walk a loop from its predecessor anchor's body up the tree to the common
ancestor and down to its successor anchor's body. Where every joint on
that path is a revolute or a ball (a universal is two revolutes), each
joint origin is a point fixed in both links the joint connects (it lies
on the rotation axis, or is the ball's centre), so the distance between
two consecutive joint origins is a constant of the link that carries
both, whatever the configuration. The loop closes these points into a
polygon: a point closure (3d) adds the anchor point as a vertex (fixed in
both anchor bodies); a frame closure (6d) welds the two anchor bodies, so
the last joint origin, carried into the predecessor body by the weld
M_pred M_succ⁻¹, is a fixed point of it. A closed polygon has no side
longer than the sum of the others; when one has, the loop can close in no
configuration, and :class:`~prr_dyn.errors.AssemblyError` says so,
naming the loop, the link of the longest side and the two lengths (m).
Paths with a prismatic (or any other) joint are not judged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from prr_dyn.model import build

#: A side must exceed the sum of the others by this much (m, per metre of
#: the mechanism's size) to count as a proof: joint origins from forward
#: kinematics carry ~1e-16 relative round-off, so 1e-9 excludes
#: coincidences while any real misfit (≥ µm) is reported.
REACH_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Polygon:
    """The closed polygon of a loop: side lengths (m) and the link of each."""
    loop: str
    lengths: tuple[float, ...]
    links: tuple[str, ...]

    @property
    def gap(self) -> float:
        """Longest side minus the sum of the others (m); > 0: cannot close."""
        longest = max(self.lengths)
        return 2.0 * longest - sum(self.lengths)

    def __str__(self) -> str:
        k = int(np.argmax(self.lengths))
        return (f"loop {self.loop!r} cannot close in any configuration: the joint origins on its "
                f"path form a polygon whose side on link {self.links[k]!r} "
                f"({self.lengths[k]:.4g} m) is longer than its other {len(self.lengths) - 1} sides "
                f"together ({sum(self.lengths) - self.lengths[k]:.4g} m), on links "
                f"{[n for i, n in enumerate(self.links) if i != k]}")


def _pivot(model: pin.Model, j: int) -> bool:
    """Whether joint j's origin is fixed in both links it connects."""
    return model.joints[j].shortname().startswith(("JointModelR", "JointModelSpherical"))


def _up(model: pin.Model, j: int) -> list[int]:
    out = []
    while j:
        out.append(j)
        j = model.parents[j]
    return out


def _common_link(model: pin.Model, i: int, j: int) -> int:
    """The link (joint id moving it) that joints i and j, consecutive on a
    loop's path, both attach to."""
    if model.parents[i] == j:
        return j
    if model.parents[j] == i:
        return i
    return model.parents[i]          # the two sides meet at their common parent


def polygon(mech, data: pin.Data, loop) -> Polygon | None:
    """The polygon of ``loop`` (a :class:`~prr_dyn.model.build.LoopFrames`)
    from ``data`` after forward kinematics at any configuration, or None if
    a joint on its path is not a revolute or a ball."""
    model = mech.model
    ja, jb = model.frames[loop.pred_frame].parentJoint, model.frames[loop.succ_frame].parentJoint
    up_a, up_b = _up(model, ja), _up(model, jb)
    common = set(up_a) & set(up_b)
    side_a = [j for j in up_a if j not in common]
    side_b = [j for j in up_b if j not in common]
    path = side_a + side_b[::-1]
    if not path or not all(_pivot(model, j) for j in path):
        return None
    points = [data.oMi[j].translation for j in path]
    links = [build.body_name(model, _common_link(model, lo, hi)) for lo, hi in zip(path[:-1], path[1:])]
    lengths = [float(np.linalg.norm(b - a)) for a, b in zip(points[:-1], points[1:])]
    M_pred, M_succ = data.oMf[loop.pred_frame], data.oMf[loop.succ_frame]
    name_a, name_b = build.body_name(model, ja), build.body_name(model, jb)
    if loop.kind == "frame":
        welded = (M_pred * M_succ.inverse()).act(points[-1])
        lengths.append(float(np.linalg.norm(points[0] - welded)))
        links.append(f"{name_a}+{name_b} (welded)")
    else:
        lengths += [float(np.linalg.norm(M_succ.translation - points[-1])),
                    float(np.linalg.norm(points[0] - M_pred.translation))]
        links += [name_b, name_a]
    return Polygon(loop.name, tuple(lengths), tuple(links))


def unclosable(mech, q: np.ndarray | None = None) -> list[Polygon]:
    """The loops that provably cannot close (see the module docstring),
    worst first."""
    model = mech.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model) if q is None else q)
    tol = REACH_TOLERANCE * max(1.0, mech.characteristic_length)
    found = [p for p in (polygon(mech, data, lf) for lf in mech.loop_frames)
             if p is not None and p.gap > tol]
    return sorted(found, key=lambda p: -p.gap)
