"""Geometric calibration errors γ of a mechanism: small placement errors as a vector.

A built plant differs from its URDF by calibration errors: link lengths,
guide directions and joint positions within manufacturing and assembly
tolerances. prr-dyn models each as a small rigid displacement δM
right-multiplied onto a nominal placement M (docs/calibration-errors.md)::

    M' = M · δM,   δM = (exp₃(δθ^), δp):   R' = R exp₃(δθ^),  p' = p + R δp

(δp in m and δθ a rotation vector in rad, both in the frame M places, i.e.
the child's). The placements that carry an error are, in this order:

* every joint placement ``model.jointPlacements[i]``, i = 1 .. njoints−1,
  named after the joint (``model.names[i]``);
* both anchor frames of every loop closure (``mech.loop_frames``), named
  ``<loop>.pred`` and ``<loop>.succ`` (their placement on the parent joint).

Each placement has six entries, ``dx dy dz`` (m) then ``rx ry rz`` (rad):
γ has 6 (njoints − 1 + 2 · loops) entries, named ``"<placement>.<component>"``,
e.g. ``"slider_1.dx"``. γ = 0 is the nominal geometry. γ is an input of the
plant's compiled functions (:mod:`prr_dyn.symbolic.step`), so any number of
geometric variations costs one compile.

Of a *planar* mechanism (:func:`planar_axis`) only the in-plane entries
(``dx dy rz`` for motion in the x-y planes) are modelled (``GeometryLayout.active``): an out-of-plane error
(a tilted axis, a z offset of a loop anchor) cannot be closed by planar
motions — in the built machine the joints' play along their axes absorbs
it — and leaving these entries out keeps the plant's functions planar
(constant zeros fold away; docs/calibration-errors.md). A non-zero inactive
entry is an :class:`InputValueError`.

The functions here are numeric (NumPy, Pinocchio) and generic: nothing is
specific to a mechanism. The symbolic side is
:func:`prr_dyn.symbolic.placements.perturb`.
"""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from prr_dyn.errors import InputValueError

__all__ = ["COMPONENTS", "GeometryLayout", "layout", "error_names", "is_planar",
           "planar_axis", "in_plane",
           "geometry_errors", "as_geometry", "calibration_errors", "placement_error",
           "displacement"]

#: The six entries of one placement error: translation (m), rotation vector (rad).
COMPONENTS = ("dx", "dy", "dz", "rx", "ry", "rz")


@dataclass(frozen=True)
class GeometryLayout:
    """Where each placement's six entries sit in γ.

    placements : names of the perturbed placements, in γ's order (joint
    i = 1 .. njoints−1 is placement i − 1, then the loop anchors);
    frames : anchor frame id → placement index, for the loop frames;
    active : mask (size,) of the entries the plant models (module docstring).
    """
    placements: tuple
    frames: dict
    active: np.ndarray

    @property
    def size(self) -> int:
        """Number of entries of γ (6 per placement)."""
        return 6 * len(self.placements)

    @property
    def names(self) -> tuple:
        """``"<placement>.<component>"`` for every entry of γ."""
        return tuple(f"{p}.{c}" for p in self.placements for c in COMPONENTS)

    def joint_slice(self, joint: int) -> slice:
        """Entries of joint ``joint``'s placement (joint ids 1 .. njoints−1)."""
        return slice(6 * (joint - 1), 6 * joint)

    def frame_slice(self, frame: int) -> slice | None:
        """Entries of a loop anchor frame's placement (None for other frames)."""
        k = self.frames.get(frame)
        return None if k is None else slice(6 * k, 6 * k + 6)


def layout(mech) -> GeometryLayout:
    """The :class:`GeometryLayout` of ``mech`` (joints, then loop anchors)."""
    model = mech.model
    names = [model.names[i] for i in range(1, model.njoints)]
    frames = {}
    for lf in mech.loop_frames:
        for role, f in (("pred", lf.pred_frame), ("succ", lf.succ_frame)):
            frames[f] = len(names)
            names.append(f"{lf.name}.{role}")
    k = planar_axis(mech)
    active = np.tile(np.ones(6, bool) if k is None else np.isin(COMPONENTS, in_plane(k)), len(names))
    return GeometryLayout(tuple(names), frames, active)


#: |entry| below which a rotation or axis entry counts as zero in :func:`planar_axis`.
PLANAR_TOLERANCE = 1e-12

_ALIGNED = {"JointModelRX": ("R", 0), "JointModelRY": ("R", 1), "JointModelRZ": ("R", 2),
            "JointModelPX": ("P", 0), "JointModelPY": ("P", 1), "JointModelPZ": ("P", 2)}


def _joint_axis(joint):
    """('R' | 'P', unit axis in the joint frame), or None for other joints."""
    name = joint.shortname()
    if name in _ALIGNED:
        kind, k = _ALIGNED[name]
        return kind, np.eye(3)[k]
    if name in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        return name[10], np.asarray(joint.extract().axis, float).reshape(3)
    return None


def planar_axis(mech) -> int | None:
    """k (0, 1, 2 for x, y, z) if ``mech`` moves in planes normal to its
    placements' common axis e_k: every joint placement and loop anchor
    placement rotates about e_k only (R e_k = e_k), every revolute axis is
    ±e_k and every prismatic axis is normal to it (to
    :data:`PLANAR_TOLERANCE`); then every body moves parallel to one world
    plane. None otherwise."""
    model = mech.model
    rotations = [model.jointPlacements[i].rotation for i in range(1, model.njoints)]
    rotations += [model.frames[f].placement.rotation for f in layout_frames(mech)]
    axes = [_joint_axis(model.joints[i]) for i in range(1, model.njoints)]
    if any(a is None for a in axes):
        return None
    for k in range(3):
        e = np.eye(3)[k]
        if any(np.abs(R[:, k] - e).max() > PLANAR_TOLERANCE for R in rotations):
            continue
        if all((abs(abs(axis[k]) - 1) if kind == "R" else abs(axis[k])) <= PLANAR_TOLERANCE
               for kind, axis in axes):
            return k
    return None


def is_planar(mech) -> bool:
    """True if ``mech`` is planar in the sense of :func:`planar_axis`."""
    return planar_axis(mech) is not None


def in_plane(k: int) -> tuple:
    """The in-plane components of a mechanism planar about e_k: the two
    translations normal to e_k and the rotation about it."""
    return tuple(c for c in COMPONENTS if (c[0] == "d") != (c[1] == "xyz"[k]))


def layout_frames(mech) -> list:
    """The loop anchor frame ids, in γ's order."""
    return [f for lf in mech.loop_frames for f in (lf.pred_frame, lf.succ_frame)]


def error_names(mech) -> tuple:
    """The names of γ's entries, in order (see the module docstring)."""
    return layout(mech).names


def _unknown(mech, names, what) -> InputValueError:
    known = layout(mech).placements
    return InputValueError(
        f"{mech.name}: unknown geometry error {what} {sorted(names)!r}; the names are "
        f"'<placement>.<component>' with placement in {list(known)} and component in "
        f"{list(COMPONENTS)}")


def geometry_errors(mech, values: dict) -> np.ndarray:
    """γ of ``mech`` with the named entries set (m | rad), the rest 0.

    ``values``: name → value, e.g. ``{"slider_1.rz": 8.7e-4, "wrist_1.dx": 1e-4}``.
    An unknown name or a non-finite value is an :class:`InputValueError`
    naming it."""
    names = error_names(mech)
    index = {k: i for i, k in enumerate(names)}
    unknown = [k for k in values if k not in index]
    if unknown:
        raise _unknown(mech, unknown, "name(s)")
    gamma = np.zeros(len(names))
    for k, v in values.items():
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise InputValueError(f"{mech.name}: geometry error {k!r} is not a number: {v!r}") from None
        if not np.isfinite(x):
            raise InputValueError(f"{mech.name}: geometry error {k!r} is {x} (must be finite)")
        gamma[index[k]] = x
    return as_geometry(mech, gamma)


def as_geometry(mech, gamma) -> np.ndarray:
    """γ checked: None → zeros (nominal); else a finite vector of
    ``layout(mech).size`` entries (:class:`InputValueError` naming the
    first bad entry otherwise)."""
    lay = layout(mech)
    size = lay.size
    if gamma is None:
        return np.zeros(size)
    try:
        g = np.asarray(gamma, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputValueError(f"{mech.name}: geometry errors are not numeric ({exc})") from None
    if g.ndim != 1 or g.size != size:
        raise InputValueError(f"{mech.name}: geometry errors need {size} entries "
                              f"(6 per placement, see error_names), got shape {g.shape}")
    bad = np.flatnonzero(~np.isfinite(g))
    if bad.size:
        k = int(bad[0])
        raise InputValueError(f"{mech.name}: geometry error {lay.names[k]!r} is {g[k]} "
                              "(must be finite)")
    off = np.flatnonzero((g != 0) & ~lay.active)
    if off.size:
        k = int(off[0])
        raise InputValueError(f"{mech.name}: geometry error {lay.names[k]!r} = {g[k]} is out of "
                              "plane; a planar mechanism models the in-plane errors "
                              f"{list(in_plane(planar_axis(mech)))} only")
    return g.copy()


def _selected(mech, which) -> np.ndarray:
    """Mask of the entries whose name matches one of the patterns ``which``
    (fnmatch, e.g. ``"slider_*.rz"``; None: all) among the modelled ones
    (``active``). A pattern that matches none is an error (a typo would
    silently draw nothing)."""
    lay = layout(mech)
    names = lay.names
    if which is None:
        return lay.active.copy()
    if isinstance(which, str):
        which = (which,)
    mask = np.zeros(len(names), bool)
    empty = []
    for pat in which:
        hit = np.array([fnmatch.fnmatchcase(k, pat) for k in names], bool) & lay.active
        if not hit.any():
            empty.append(pat)
        mask |= hit
    if empty:
        raise _unknown(mech, empty, "pattern(s) matching nothing:")
    return mask


def calibration_errors(mech, rng, translation_tol: float = 0.0, rotation_tol: float = 0.0, *,
                       which=None, distribution: str = "uniform") -> np.ndarray:
    """One seeded draw of γ within the tolerances.

    ``translation_tol`` (m) bounds |dx|, |dy|, |dz|; ``rotation_tol`` (rad)
    bounds |rx|, |ry|, |rz|. ``which``: name patterns (fnmatch) of the
    entries drawn (None: every modelled entry), e.g. ``"slider_*.rz"``, or a
    mapping pattern → (translation_tol, rotation_tol) for per-placement
    tolerances (then ``translation_tol``, ``rotation_tol`` are unused; a
    later pattern overrides an earlier one); the others stay 0. ``distribution``: ``"uniform"`` on
    [−tol, tol], or ``"gaussian"`` with σ = tol/3 truncated to ±tol (a
    tolerance read as a 3σ band). ``rng``: a ``numpy.random.Generator``.
    """
    if distribution not in ("uniform", "gaussian"):
        raise InputValueError(f"distribution must be 'uniform' or 'gaussian', got {distribution!r}")
    if isinstance(which, dict):
        bands = [(pat, tuple(tols)) for pat, tols in which.items()]
    else:
        bands = [(which, (translation_tol, rotation_tol))]
    size = layout(mech).size
    tol = np.zeros(size)
    rotation = np.tile(np.arange(6) >= 3, size // 6)
    for pat, (t_tol, r_tol) in bands:
        for name, v in (("translation_tol", t_tol), ("rotation_tol", r_tol)):
            if not (np.isfinite(v) and v >= 0):
                raise InputValueError(f"{name} must be finite and >= 0, got {v!r}")
        mask = _selected(mech, pat)
        tol[mask] = np.where(rotation, r_tol, t_tol)[mask]
    if distribution == "uniform":
        x = rng.uniform(-1.0, 1.0, size)
    else:
        x = np.clip(rng.normal(0.0, 1.0 / 3.0, size), -1.0, 1.0)
    return x * tol


def displacement(d) -> pin.SE3:
    """δM = (exp₃(δθ), δp) of one placement's six entries (m, rad)."""
    d = np.asarray(d, float)
    return pin.SE3(pin.exp3(d[3:6]), d[0:3].copy())


def placement_error(nominal: pin.SE3, actual: pin.SE3) -> np.ndarray:
    """The six entries (δp, δθ) with ``actual = nominal · δM`` (m, rad):
    δM = nominal⁻¹ actual, δθ = log₃ of its rotation (|δθ| < π)."""
    dM = nominal.inverse() * actual
    return np.concatenate([dM.translation, pin.log3(dM.rotation)])
