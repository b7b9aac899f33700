"""What the convex synchronized (C-S) design of thesis ch. 6 needs from a
mechanism and an experiment: :class:`CSDesignInputs`.

The design (:mod:`.design`) reads nothing of the mechanism but these:

* ``rho`` (n,), the joint travels of the design step (m | rad): the
  synchronization goal (6.11) q_i/ρ_i and its matrix S (6.17);
* ``translation`` (m), the length of the design step's translation (the
  denominator of PPA) and ``rows``, the task coordinates PPA and ST measure
  (the positional ones);
* ``box``, the parameter box of the robustness specification: a parameter
  set θ → π and the (lower, upper) bounds of θ and of the drive-inertia
  factor, whose vertices give M* (6.84) and the robust test signals;
* ``configurations``, closed configurations q (nq,) that sample the
  workspace for L, U of (6.84);
* ``payload_pi``, π of the plant with the experiment's payload (a robust
  test signal), or None;
* the bounds: PPA (%), the ST band (m) and its time after the end of the
  motion (s), and R (None: 1/M* (6.85)), with ``scaling`` saying where each
  came from.

Two factories make them, with one signature (``InputsFactory``):
:func:`generic_inputs` derives them from any mechanism's model and the
experiment (below); the thesis's P-R-R presets have their own
(:mod:`prr_dyn.thesis.ch6_inputs`: the thesis's parameter set and box, its
workspace square, its payload, its bounds), attached to the presets as the
``design_inputs`` option of the ``cs`` controller.

The generic derivation
----------------------
* Scope (:func:`check_scope`): as many drives as task coordinates (the task
  Jacobian J_x square, so J_x⁻¹ maps the joint error to the task error of
  PPA and ST), at least one positional task coordinate. Idle motions that
  reach the task are refused when the mechanism is loaded
  (:mod:`prr_dyn.model.mobility`); those that do not are locked there and
  do not enter the design.
* Design step: from the path's first vertex to the vertex farthest from it
  (positional coordinates); ρ = q(arrival there) − q(start) from the
  experiment's own joint-space reference (its inverse kinematics). For
  ``ch6-step`` this is the whole step, as the thesis has it.
* Box: the experiment's ``parameters`` if it has them, else one mass per
  link family (links named ``<stem>_<k>`` with equal masses share one,
  :func:`link_families`); each mass within ±:data:`BOX_SPREAD` of the
  model's, the drive inertia within :data:`ARMATURE_FACTOR` of the URDF's
  (choices, narrower than the thesis's box: their constants say why; the
  adaptive controllers' initial estimate θ̂(0) of an experiment file is a
  start of the estimator, not a bound of the plant).
* Workspace: :data:`PATH_SAMPLES` closed configurations along the
  reference, and the corners of the box spanned by the path's vertices
  (every task coordinate) that the inverse kinematics reaches within the
  joint limits without leaving the path's assembly and working mode.
* Bounds, unless given: PPA the thesis's :data:`THESIS_PPA_BOUND` % (a
  percentage of the step: dimensionless, unscaled); the ST band the
  thesis's :data:`THESIS_BAND` m scaled by the step's translation relative
  to the thesis's :data:`THESIS_STEP` m step; the settle time the thesis's
  :data:`THESIS_SETTLE_AFTER` s after the end of the motion (a time,
  unscaled); R = 1/M* (6.85).

SI units throughout (m, rad, kg, s).
"""
from __future__ import annotations

import itertools
import re
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from prr_dyn.errors import (
    ClosureError,
    ControllerScopeError,
    InputValueError,
    SingularConfiguration,
    UnreachablePose,
)
from prr_dyn.identification.parameters import SHARED_MASS_RTOL, mass_set
from prr_dyn.model import closure, inverse_kinematics, kinematics

__all__ = ["CSDesignInputs", "MassBox", "InputsFactory", "generic_inputs", "check_scope",
           "link_families", "position_rows", "default_bounds", "THESIS_STEP", "THESIS_PPA_BOUND",
           "THESIS_BAND", "THESIS_SETTLE_AFTER", "BOX_SPREAD", "ARMATURE_FACTOR", "PATH_SAMPLES",
           "MAX_BOX_PARAMETERS"]

#: m: the translation of the thesis's design step, ch6-step's 30 mm y step (ch. 6.4).
THESIS_STEP = 0.03
#: %: PPA bound of the ch6-step design (a choice, docs/controllers.md, "cs").
THESIS_PPA_BOUND = 0.05
#: m: ST band of the ch6-step design (about three encoder counts of 1.5 µm).
THESIS_BAND = 5e-6
#: s: ST applies from this long after the end of the motion on.
THESIS_SETTLE_AFTER = 0.03
#: Relative half-width of the generic mass box (a choice): ±5 %, masses of
#: parts known from weighing or CAD to a few percent. The thesis's box is
#: wider (−4 % to +21 % on the platform) because its lower ends are its ch. 5
#: initial estimates and its upper ends include the payload, which the design
#: covers here as a test signal of its own.
BOX_SPREAD = 0.05
#: The drive-inertia factor of the generic box (a choice): ±10 % of the
#: URDF's reflected motor inertia, a datasheet value. The thesis's box takes
#: 0.5 to 2 because its datasheet gives the P-R-R motor's rotor only (the
#: ball screw and coupling add an unknown inertia, mismatch.ParameterBox).
ARMATURE_FACTOR = (0.9, 1.1)
#: Closed configurations of the reference in the generic workspace sample.
PATH_SAMPLES = 25
#: At most this many box parameters (2^(k+1) vertices, each a robust test
#: signal of the design): name fewer groups in the experiment's ``parameters``.
MAX_BOX_PARAMETERS = 6


@dataclass(frozen=True)
class MassBox:
    """A box of the plant's parameters θ of ``pset``
    (:class:`~prr_dyn.identification.parameters.ParameterSet`, π = π(θ)):
    ``lower`` ≤ θ ≤ ``upper`` (the set's units, kg for masses), and the
    drive inertia f·J (J the URDF's reflected motor inertia) with f in
    ``armature_factor``. The same interface as the thesis's
    :class:`~.mismatch.ParameterBox`: :meth:`vertices`, :meth:`parameter_set`."""
    pset: object
    lower: np.ndarray
    upper: np.ndarray
    armature_factor: tuple = ARMATURE_FACTOR

    def __post_init__(self):
        lo, hi = np.asarray(self.lower, float), np.asarray(self.upper, float)
        k = self.pset.size
        if lo.shape != (k,) or hi.shape != (k,):
            raise InputValueError(f"mass box: lower and upper need {k} values (one per parameter "
                                  f"{list(self.pset.names)}), got {lo.shape}, {hi.shape}")
        f_lo, f_hi = self.armature_factor
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo > 0)
                and np.all(lo <= hi) and np.isfinite(f_lo) and np.isfinite(f_hi) and 0 < f_lo <= f_hi):
            raise InputValueError(f"mass box must be 0 < lower <= upper, got {lo}, {hi}, "
                                  f"armature factor {self.armature_factor}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @property
    def names(self) -> tuple:
        return tuple(self.pset.names)

    def parameter_set(self, mech):
        """The parameter set θ → π of the box (``mech`` unused: the set is the box's)."""
        return self.pset

    def vertices(self):
        """All 2^(k+1) corners (θ (k,), armature factor)."""
        for *theta, f in itertools.product(*zip(self.lower, self.upper, strict=True),
                                           self.armature_factor):
            yield np.array(theta), f

    def describe(self) -> dict:
        return {"parameters": {n: [float(a), float(b)] for n, a, b in
                               zip(self.names, self.lower, self.upper, strict=True)},
                "units": list(self.pset.units), "armature_factor": [float(x) for x in self.armature_factor]}


def _is_number(v) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)


@dataclass(frozen=True)
class CSDesignInputs:
    """What the ch. 6 design needs (module docstring). ``rho`` (n,) m | rad;
    ``translation`` m; ``rows`` the task rows of PPA and ST; ``box`` a
    :class:`MassBox` or :class:`~.mismatch.ParameterBox`; ``configurations``
    closed q (nq,) of the workspace sample, ``poses`` their task poses;
    ``payload_pi`` (n_π,) or None; ``ppa_bound`` %, ``band`` m,
    ``settle_after`` s, ``r_bound`` (None: 1/M*); ``scaling`` {bound: how it
    was set}; ``source`` which factory made them."""
    rho: np.ndarray
    translation: float
    rows: tuple
    box: object
    configurations: tuple
    poses: tuple
    payload_pi: np.ndarray | None
    ppa_bound: float
    band: float
    settle_after: float
    r_bound: float | None = None
    scaling: dict = field(default_factory=dict)
    source: str = "generic"

    def __post_init__(self):
        for k, low in (("ppa_bound", "> 0"), ("band", "> 0"), ("settle_after", ">= 0"), ("r_bound", "> 0")):
            v = getattr(self, k)
            if v is None and k == "r_bound":
                continue
            ok = _is_number(v) and np.isfinite(v) and (v >= 0 if low == ">= 0" else v > 0)
            if not ok:
                raise InputValueError(f"cs design: {k} must be a finite number {low}, got {v!r}")
        if not (np.isfinite(self.translation) and self.translation > 0):
            raise ControllerScopeError("cs design: the design step does not translate the task frame "
                                       "(PPA is a percentage of the translation, (6.90))")
        if not self.configurations:
            raise InputValueError("cs design: no workspace configuration for M* (6.84)")

    def describe(self) -> dict:
        """The inputs as JSON-ready numbers (the run's report)."""
        box = self.box.describe() if hasattr(self.box, "describe") else {}
        return {"source": self.source, "rho": [float(x) for x in self.rho],
                "step_translation_m": float(self.translation), "rows": list(self.rows),
                "box": box, "workspace_configurations": len(self.configurations),
                "payload": self.payload_pi is not None, "scaling": dict(self.scaling)}


#: ``factory(mech, experiment, reference, *, ppa_bound=None, band=None,
#: settle_after=None) -> CSDesignInputs``: the bounds given (None: the default).
InputsFactory = Callable[..., CSDesignInputs]


def position_rows(mech) -> tuple:
    """The positional task coordinates (x, y, z; not rx, ry, rz) of ``mech``."""
    return tuple(i for i, c in enumerate(mech.task_coordinates) if not c.startswith("r"))


def check_scope(mech) -> None:
    """:class:`ControllerScopeError` if the ch. 6 design does not cover
    ``mech`` (module docstring, "Scope")."""
    m, n = len(mech.task_coordinates), mech.n
    coords = " ".join(mech.task_coordinates)
    if n > m:
        raise ControllerScopeError(
            f"{mech.name}: the cs design needs as many drives as task coordinates: {n} drives "
            f"({', '.join(mech.actuated_joints)}) for {m} task coordinates ({coords}) is redundant "
            "actuation with respect to the task; the task error Δx = J_x e of PPA and ST and the "
            "joint travels ρ of (6.11) are then not determined by the task path")
    if n < m:
        raise ControllerScopeError(
            f"{mech.name}: the cs design needs as many drives as task coordinates: {n} drives for "
            f"{m} task coordinates ({coords}); the task path cannot be followed by the drives alone")
    if not position_rows(mech):
        raise ControllerScopeError(f"{mech.name}: the task coordinates ({coords}) are all angles; PPA "
                                   "and ST (6.90) measure a translation of the task frame")


def link_families(mech):
    """One mass (kg, geometry known) per family of links: links named
    ``<stem>_<k>`` (k a number, optionally followed by letters: ``rod_1a``)
    with equal masses share ``m_<stem>``, any other link with
    a mass has its own ``m_<link>`` (the links of
    :func:`prr_dyn.control.adaptive.default_parameter_set`)."""
    links = [(name, li.mass) for name, li in mech.description.inertials.items()
             if li.mass > 0 and mech.model.existFrame(name)]
    groups: dict = {}
    for name, mass in links:
        stem = re.sub(r"_\d+[a-z]*$", "", name)
        groups.setdefault(stem, []).append((name, mass))
    out = {}
    for stem, members in groups.items():
        masses = [m for _, m in members]
        if len(members) > 1 and max(masses) - min(masses) <= SHARED_MASS_RTOL * max(masses):
            out[f"m_{stem}"] = tuple(n for n, _ in members)
        else:
            out.update({f"m_{n}": (n,) for n, _ in members})
    return mass_set(mech, out)


def default_bounds(translation: float, *, ppa_bound=None, band=None, settle_after=None,
                   where: str = "option") -> tuple[float, float, float, dict]:
    """(ppa_bound %, band m, settle_after s, scaling): the bounds given
    (``where`` they came from), else the thesis's scaled to a design step of
    ``translation`` m (module docstring)."""
    for k, v in (("ppa_bound", ppa_bound), ("band", band), ("settle_after", settle_after)):
        if v is not None and not _is_number(v):
            raise InputValueError(f"cs design: {k} must be a number, got {v!r}")
    ratio = translation / THESIS_STEP
    scaling = {"step_translation_m": float(translation), "thesis_step_m": THESIS_STEP,
               "step_ratio": float(ratio)}
    if ppa_bound is None:
        ppa_bound = THESIS_PPA_BOUND
        scaling["PPA"] = (f"thesis's {THESIS_PPA_BOUND:g} % of the step: a percentage, dimensionless, "
                          "unscaled")
    else:
        scaling["PPA"] = f"given ({where})"
    if band is None:
        band = THESIS_BAND * ratio
        scaling["ST_band"] = (f"thesis's {THESIS_BAND:g} m x step {translation:.4g} m / "
                              f"{THESIS_STEP:g} m = {band:.4g} m")
    else:
        scaling["ST_band"] = f"given ({where})"
    if settle_after is None:
        settle_after = THESIS_SETTLE_AFTER
        scaling["ST_time"] = (f"thesis's {THESIS_SETTLE_AFTER:g} s after the end of the motion: a "
                              "time, unscaled")
    else:
        scaling["ST_time"] = f"given ({where})"
    return float(ppa_bound), float(band), float(settle_after), scaling


def _design_step(mech, experiment, reference) -> tuple[int, float, int]:
    """(k, translation m, vertex): the reference sample where the path first
    arrives at the vertex farthest from its first one (positional rows),
    that distance and the vertex's index."""
    rows = list(position_rows(mech))
    V = np.asarray(experiment.vertices, float)
    d = np.linalg.norm(V[:, rows] - V[0, rows], axis=1)
    far = int(np.argmax(d))
    gap = np.linalg.norm(reference.x - V[far][None, :], axis=1)
    return int(np.argmin(gap)), float(d[far]), far


def _box(mech, experiment) -> MassBox:
    pset = experiment.parameter_set(mech) if experiment is not None else None
    if pset is None:
        pset = link_families(mech)
    if pset.size > MAX_BOX_PARAMETERS:
        raise InputValueError(
            f"{mech.name}: the cs parameter box has {pset.size} parameters ({', '.join(pset.names)}): "
            f"2^{pset.size + 1} vertices, more than the design's {2 ** (MAX_BOX_PARAMETERS + 1)}; name "
            f"at most {MAX_BOX_PARAMETERS} groups in the experiment's 'parameters'")
    nominal = np.asarray(pset.nominal, float)
    return MassBox(pset, (1.0 - BOX_SPREAD) * nominal, (1.0 + BOX_SPREAD) * nominal, ARMATURE_FACTOR)


def _branch(mech, q) -> float:
    """sign det J_x at the closed configuration q: it changes where the
    mechanism changes its assembly or working mode (through a singularity)."""
    return float(np.sign(np.linalg.det(kinematics.task_jacobian(mech.state(q[mech.idx_qa], q_guess=q)))))


def _workspace(mech, experiment, reference) -> tuple[tuple, tuple, int]:
    """(configurations, poses, corners not reached) of the module docstring:
    a corner counts as reached if the inverse kinematics converges there
    within the joint limits on the path's branch (sign of det J_x)."""
    N = len(reference.t)
    ks = np.unique(np.linspace(0, N - 1, min(PATH_SAMPLES, N)).round().astype(int))
    confs = [np.array(reference.q_full[k], float) for k in ks]
    poses = [np.array(reference.x[k], float) for k in ks]
    V = np.asarray(experiment.vertices, float)
    lo, hi = V.min(axis=0), V.max(axis=0)
    corners = {tuple(c) for c in itertools.product(*zip(lo, hi, strict=True))}
    ik = experiment.ik(mech) if getattr(experiment, "ik", None) is not None else None
    qlo, qhi = mech.model.lowerPositionLimit, mech.model.upperPositionLimit
    missed = 0
    for corner in sorted(corners):
        pose = np.array(corner)
        guess = confs[int(np.argmin([np.linalg.norm(p - pose) for p in poses]))]
        try:
            if ik is not None:
                q = closure.solve(mech, mech.data, np.asarray(ik(pose), float), guess)
            else:
                q = inverse_kinematics.solve(mech, pose, guess)
        except (UnreachablePose, ClosureError, SingularConfiguration):
            missed += 1
            continue
        if np.any(q < qlo - 1e-12) or np.any(q > qhi + 1e-12) or _branch(mech, q) != _branch(mech, guess):
            missed += 1
            continue
        confs.append(q)
        poses.append(pose)
    return tuple(confs), tuple(poses), missed


def generic_inputs(mech, experiment, reference, *, ppa_bound=None, band=None,
                   settle_after=None) -> CSDesignInputs:
    """The :class:`CSDesignInputs` of any mechanism in scope
    (:func:`check_scope`) from its model and the experiment (module
    docstring, "The generic derivation"); ``reference`` the experiment's
    joint-space reference (:class:`~prr_dyn.simulation.trajectory.Reference`).
    Bounds given here win over the scaled defaults."""
    check_scope(mech)
    if experiment is None or reference is None:
        raise InputValueError("the cs design needs an experiment and its reference (the joint "
                              "travels rho of (6.11) and the specifications come from them)")
    k, translation, far = _design_step(mech, experiment, reference)
    if not translation > 0:
        raise ControllerScopeError(f"experiment {experiment.name!r}: no vertex of the path is away "
                                   "from the first in the positional task coordinates; PPA (6.90) is "
                                   "a percentage of the design step's translation")
    rho = np.asarray(reference.q[k] - reference.q[0], float)
    ppa, bnd, st, scaling = default_bounds(translation, ppa_bound=ppa_bound, band=band,
                                           settle_after=settle_after)
    box = _box(mech, experiment)
    confs, poses, missed = _workspace(mech, experiment, reference)
    scaling["R"] = "1/M* (6.85) over the parameter box and the workspace sample"
    scaling["design_step"] = (f"vertex 0 -> vertex {far} (the farthest from the start), reached "
                              f"at t = {reference.t[k]:.4f} s")
    scaling["workspace"] = (f"{len(confs)} configurations: along the path and the reachable corners "
                            f"of the vertices' box ({missed} corners not reached)")
    payload = experiment.payload.pi(mech) if getattr(experiment, "payload", None) is not None else None
    return CSDesignInputs(rho, translation, position_rows(mech), box, confs, poses, payload,
                          ppa, bnd, st, None, scaling, "generic")
