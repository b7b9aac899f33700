"""Loops that cannot close: a proof from distances.

Walk a loop from its predecessor anchor's body up the tree to the common
ancestor and down to its successor anchor's body (:func:`loop_path`). The
origin of a revolute or a ball on that path (a universal is two revolutes)
is a point fixed in both links the joint connects (it lies on the rotation
axis, or is the ball's centre): a *vertex*. The loop closes the vertices
into a polygon: a point closure (3d) adds the anchor point as a vertex
(fixed in both anchor bodies); a frame closure (6d) welds the two anchor
bodies, so the last vertex, carried into the predecessor body by the weld
M_pred M_succ⁻¹, is a fixed point of it. Between two consecutive vertices
the side is a constant of the link that carries both, or, where prismatic
joints lie between them, the vector d + Σ s_k u_k of their travels s_k
along their axes u_k (prismatic joints do not rotate, so d and the u_k
are constants of the links at either end): its length ranges over
[min, max] of ‖d + Σ s_k u_k‖ for the travels within the joints' limits
(unbounded: max = ∞). A closed polygon has no side longer than the sum of
the others; when a side's shortest length exceeds the longest the others
reach together, the loop cannot close, and
:class:`~prr_dyn.errors.AssemblyError` says so, naming the loop, the links
of the sides, their lengths (m) and the prismatic joints with their travel.
Paths with any other joint (helical, planar, ...) are not judged.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
import pinocchio as pin
from scipy.optimize import lsq_linear

from prr_dyn.model import build

#: A side must exceed the sum of the others by this much (m, per metre of
#: the mechanism's size) to count as a proof: joint origins from forward
#: kinematics carry ~1e-16 relative round-off, so 1e-9 excludes
#: coincidences while any real misfit (≥ µm) is reported.
REACH_TOLERANCE = 1e-9

#: Largest number of prismatic joints on one side whose longest length is
#: found over the corners of their travel box (2^k corners); beyond it the
#: side counts as unbounded, which weakens the proof but never falsifies it.
MAX_CORNER_SLIDES = 10


@dataclass(frozen=True)
class Slide:
    """A prismatic joint on a side: its travel from the configuration the
    polygon was taken at (m; ±inf where its limit is unbounded)."""
    joint: str
    lower: float
    upper: float


@dataclass(frozen=True)
class Polygon:
    """The closed polygon of a loop: per side its shortest and longest
    length (m; equal for a rigid side), its link(s) and its prismatic joints."""
    loop: str
    shortest: tuple[float, ...]
    longest: tuple[float, ...]
    links: tuple[str, ...]
    slides: tuple[tuple[Slide, ...], ...]

    @property
    def lengths(self) -> tuple[float, ...]:
        """The side lengths (m) of a polygon without prismatic joints."""
        return self.shortest

    def _worst(self) -> int:
        total = sum(self.longest)
        return int(np.argmax([lo - (total - hi) for lo, hi in zip(self.shortest, self.longest, strict=True)]))

    @property
    def gap(self) -> float:
        """Largest shortest side minus the longest the others reach together
        (m); > 0: cannot close."""
        k = self._worst()
        return self.shortest[k] - (sum(self.longest) - self.longest[k])

    def __str__(self) -> str:
        k = self._worst()
        others = sum(self.longest) - self.longest[k]
        slides = [s for side in self.slides for s in side]
        where = ("in any configuration" if all(np.isinf([s.lower for s in slides] + [s.upper for s in slides]))
                 else "within the travel of its prismatic joints")
        travel = (f"; travel from here of {', '.join(f'{s.joint!r} [{s.lower:.4g}, {s.upper:.4g}] m' for s in slides)}"
                  if slides else "")
        side = (f"{self.shortest[k]:.4g} m" if self.shortest[k] == self.longest[k]
                else f"at least {self.shortest[k]:.4g} m")
        rigid = all(lo == hi for lo, hi in zip(self.shortest, self.longest, strict=True))
        reach = (f"is longer than its other {len(self.links) - 1} sides together" if rigid else
                 f"is longer than its other {len(self.links) - 1} sides reach together at most")
        return (f"loop {self.loop!r} cannot close {where}: the joint origins on its path form a "
                f"polygon whose side on link {self.links[k]!r} ({side}) {reach} ({others:.4g} m), "
                f"on links {[n for i, n in enumerate(self.links) if i != k]}{travel}")


def _pivot(model: pin.Model, j: int) -> bool:
    """Whether joint j's origin is fixed in both links it connects."""
    return model.joints[j].shortname().startswith(("JointModelR", "JointModelSpherical"))


def _prismatic(model: pin.Model, j: int) -> bool:
    return model.joints[j].shortname() in ("JointModelPX", "JointModelPY", "JointModelPZ",
                                           "JointModelPrismaticUnaligned")


def _up(model: pin.Model, j: int) -> list[int]:
    out = []
    while j:
        out.append(j)
        j = model.parents[j]
    return out


def _sides(model: pin.Model, loop) -> tuple[list[int], list[int]]:
    """Joint ids from each anchor's body up to, not including, the common ancestor."""
    ja, jb = model.frames[loop.pred_frame].parentJoint, model.frames[loop.succ_frame].parentJoint
    up_a, up_b = _up(model, ja), _up(model, jb)
    common = set(up_a) & set(up_b)
    return [j for j in up_a if j not in common], [j for j in up_b if j not in common]


def loop_path(model: pin.Model, loop) -> list[int]:
    """The joints the closure rows of ``loop`` depend on.

    Parameters
    ----------
    model : pin.Model
    loop : LoopFrames
        A loop of the mechanism (:class:`~prr_dyn.model.build.LoopFrames`).

    Returns
    -------
    list of int
        Joint ids from the predecessor anchor's body up to the common
        ancestor, then down to the successor anchor's body.
    """
    side_a, side_b = _sides(model, loop)
    return side_a + side_b[::-1]


def _common_link(model: pin.Model, i: int, j: int) -> int:
    """The link (joint id moving it) that joints i and j, consecutive on a
    loop's path, both attach to."""
    if model.parents[i] == j:
        return j
    if model.parents[j] == i:
        return i
    return model.parents[i]          # the two sides meet at their common parent


def _length_range(d: np.ndarray, axes: list, slides: list) -> tuple[float, float]:
    """min and max of ‖d + Σ s_k u_k‖ (m) over s_k ∈ [lower_k, upper_k]."""
    d = d + sum((s.lower * u for u, s in zip(axes, slides, strict=True) if s.lower == s.upper), np.zeros(3))
    moving = [(u, s) for u, s in zip(axes, slides, strict=True) if s.lower != s.upper]   # a locked joint is rigid
    axes, slides = [u for u, _ in moving], [s for _, s in moving]
    if not axes:
        n = float(np.linalg.norm(d))
        return n, n
    U = np.array(axes).T
    lo, hi = np.array([s.lower for s in slides]), np.array([s.upper for s in slides])
    shortest = float(np.linalg.norm(U @ lsq_linear(U, -d, bounds=(lo, hi), method="bvls").x + d))
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or len(axes) > MAX_CORNER_SLIDES:
        return shortest, np.inf
    longest = max(float(np.linalg.norm(d + U @ np.array(c))) for c in product(*zip(lo, hi, strict=True)))
    return shortest, longest


def polygon(mech, data: pin.Data, loop, travel=None) -> Polygon | None:
    """The polygon of ``loop`` (a :class:`~prr_dyn.model.build.LoopFrames`)
    from ``data`` after forward kinematics at a configuration q.

    Parameters
    ----------
    mech : Mechanism
    data : pin.Data
        After ``pin.framesForwardKinematics`` at q.
    loop : LoopFrames
    travel : dict, optional
        Joint id → (lower, upper): each prismatic joint's travel from q (m,
        ±inf unbounded). Without it, a path with a prismatic joint is not
        judged.

    Returns
    -------
    Polygon or None
        None if a joint on the path is neither a revolute, a ball nor (with
        ``travel``) a prismatic joint.
    """
    model = mech.model
    side_a, side_b = _sides(model, loop)
    path = side_a + side_b[::-1]
    if not path or not all(_pivot(model, j) or (travel is not None and _prismatic(model, j))
                           for j in path):
        return None
    ja, jb = model.frames[loop.pred_frame].parentJoint, model.frames[loop.succ_frame].parentJoint
    # links[k] lies between node k and node k+1; node 0 is the predecessor
    # anchor, nodes 1..n the path's joints, node n+1 the successor anchor
    links = ([build.body_name(model, ja)]
             + [build.body_name(model, _common_link(model, lo, hi))
                for lo, hi in zip(path[:-1], path[1:], strict=True)]
             + [build.body_name(model, jb)])
    M_pred, M_succ = data.oMf[loop.pred_frame], data.oMf[loop.succ_frame]
    vertices = [(0, M_pred.translation)] + [(k + 1, data.oMi[j].translation) for k, j in enumerate(path)
                                            if _pivot(model, j)] + [(len(path) + 1, M_succ.translation)]
    on_a = set(side_a)

    def slide(k):                                  # node k (a prismatic joint): axis, travel
        j = path[k - 1]
        u = data.oMi[j].rotation @ build.joint_axis(model.joints[j])
        lo, hi = travel[j]
        # raising s moves the nodes below j: on the way up (side a) the earlier ones
        return (-u if j in on_a else u), Slide(model.names[j], float(lo), float(hi))

    sides = []                                     # (first node, last node, d, axes, slides)
    for (p, a), (r, b) in zip(vertices[:-1], vertices[1:], strict=True):
        moving = [slide(k) for k in range(p + 1, r)]
        sides.append([p, r, b - a, [m[0] for m in moving], [m[1] for m in moving]])
    if loop.kind == "frame" and len(vertices) >= 3:
        # weld: the last vertex carried into the predecessor body closes the
        # polygon on the first; the anchors are no vertices
        weld = M_pred * M_succ.inverse()
        head, tail = sides[0], sides[-1]
        d = head[2] + weld.rotation @ tail[2]        # (first − anchor) + (anchor − last), welded
        sides = sides[1:-1] + [[tail[0], head[1], d, [weld.rotation @ u for u in tail[3]] + head[3],
                                tail[4] + head[4]]]
        name_a, name_b = build.body_name(model, ja), build.body_name(model, jb)
    shortest, longest, names = [], [], []
    for k, (p, r, d, axes, slides) in enumerate(sides):
        lo, hi = _length_range(np.asarray(d, float), axes, slides)
        shortest.append(lo)
        longest.append(hi)
        if loop.kind == "frame" and len(vertices) >= 3 and k == len(sides) - 1:
            crossed = links[p:] + links[:r]
            crossed = [n for n in crossed if n not in (name_a, name_b)]
            names.append(" + ".join([f"{name_a}+{name_b} (welded)"] + crossed) if crossed
                         else f"{name_a}+{name_b} (welded)")
        else:
            names.append(" + ".join(links[p:r]))
    return Polygon(loop.name, tuple(shortest), tuple(longest), tuple(names),
                   tuple(tuple(s[4]) for s in sides))


def travel_within_limits(model: pin.Model, q: np.ndarray) -> dict:
    """The travel of every prismatic joint from q within its limits.

    Parameters
    ----------
    model : pin.Model
    q : np.ndarray
        A configuration (nq).

    Returns
    -------
    dict
        Joint id → (lower − q_j, upper − q_j) (m; ±inf where unbounded).
    """
    out = {}
    for j in range(1, model.njoints):
        if _prismatic(model, j):
            i = model.idx_qs[j]
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            out[j] = (-np.inf if lo <= -1e300 else lo - q[i], np.inf if hi >= 1e300 else hi - q[i])
    return out


def unclosable(mech, q: np.ndarray | None = None, *, within_limits: bool = False) -> list[Polygon]:
    """The loops that provably cannot close (see the module docstring).

    Parameters
    ----------
    mech : Mechanism
    q : np.ndarray, optional
        Where the polygons are taken (nq; default the neutral
        configuration); any configuration gives the same proof.
    within_limits : bool
        Prismatic travel within the joints' limits (a proof that no
        assembly within them exists) instead of unbounded (a proof for
        every configuration).

    Returns
    -------
    list of Polygon
        The polygons whose gap exceeds :data:`REACH_TOLERANCE` (m per metre
        of the characteristic length), largest gap first.
    """
    model = mech.model
    data = model.createData()
    q = pin.neutral(model) if q is None else q
    pin.framesForwardKinematics(model, data, q)
    travel = travel_within_limits(model, q)
    if not within_limits:
        travel = {j: (-np.inf, np.inf) for j in travel}
    tol = REACH_TOLERANCE * max(1.0, mech.characteristic_length)
    found = [p for p in (polygon(mech, data, lf, travel) for lf in mech.loop_frames)
             if p is not None and p.gap > tol]
    return sorted(found, key=lambda p: -p.gap)
