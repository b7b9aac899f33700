"""The model mismatch of the C-S design (ch. 6.4): the perturbation ς
(6.47)-(6.49) that the feedback-linearized loop sees, and the robustness
bound M* (6.84)-(6.85).

With the feedback-linearizing law τ = Ĥ(q̈^d + v) + Ĉq̇ + Ĝ (6.21) on the
plant H_p q̈ + C_p q̇ + G_p + B q̇ = τ, q̈ = q̈^d + v + ς with

    ς = (H_p⁻¹Ĥ − I)(q̈^d + v) − H_p⁻¹((C_p − Ĉ)q̇ + G_p − Ĝ + B q̇)

(docs/departures.md §6: the thesis's I − HĤ⁻¹ has its factors in the wrong
order). :func:`perturbation_signal` evaluates it along a reference;
:func:`mismatch_bound` gives L, U, the extreme eigenvalues of H_p⁻¹Ĥ over the
workspace and a :class:`ParameterBox` of plant parameters, and
M* = max(1 − L, U − 1) (6.84), so that the robustness specification is
‖T*‖∞ ≤ 1/M* (6.85). :mod:`.specs` uses both.

All model queries run on the compiled functions of the mechanism (those
of :class:`~prr_dyn.control.base.ControllerModel`; SI units: kg, m, N). A
plant here is what the perturbation depends on, its π, drive inertia and
damping (:class:`PlantParameters`; a
:class:`~prr_dyn.simulation.config.PlantConfig` has the same fields).
"""
from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.identification.parameters import _pi0, thesis_set
from prr_dyn.model import inverse_kinematics

from ..base import ControllerModel

__all__ = ["Dynamics", "PlantParameters", "perturbation_signal", "perturbation_signals", "ParameterBox",
           "MismatchBound", "workspace_poses", "mismatch_bound", "box_plants", "run_mismatch"]


# --------------------------------------------------------------------------
# model queries on the compiled functions of the mechanism
# --------------------------------------------------------------------------

#: The compiled functions of a mechanism a caller already has ({mech: resources}).
_RESOURCES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class Dynamics:
    """H(q; π), C(q, q̇; π)q̇ + G(q; π) of a mechanism for any π, from the
    compiled Slotine-Li regressor Y (Y π = H u̇ + C(q, q̇)u + G), at closed
    configurations q (nv,). Inertias exclude the armature (added by callers).
    ``res``: the mechanism's compiled functions (default: those given to
    :meth:`use`, else a :class:`~prr_dyn.control.base.ControllerModel`'s;
    a new ControllerModel writes its armature into the mechanism's shared
    compiled model, so callers that run a controller give theirs first)."""

    @staticmethod
    def use(mech, res) -> None:
        """Take ``res`` (e.g. a controller model's ``res``) for ``mech`` from now on."""
        _RESOURCES[mech] = res

    def __init__(self, mech, res=None):
        self.mech = mech
        if res is None:
            res = _RESOURCES.get(mech)
        if res is None:
            res = ControllerModel(mech, mech.drive_armature).res
            _RESOURCES[mech] = res
        self.res = res
        self.Y = self.res.compiled.Y_slotine_li
        self.n = mech.n

    def inertia_regressors(self, q_full) -> np.ndarray:
        """(n, n, n_π): H(π)[:, i] = Yh[i] π."""
        n = self.n
        z = np.zeros(n)
        Y0 = np.array(self.Y(q_full, z, z, z), float)
        out = []
        for i in range(n):
            e = np.zeros(n)
            e[i] = 1.0
            out.append(np.array(self.Y(q_full, z, z, e), float) - Y0)
        return np.array(out)

    def inertia(self, q_full, pi) -> np.ndarray:
        return np.einsum("ijk,k->ji", self.inertia_regressors(q_full), pi)

    def bias(self, q_full, dq_a, pi) -> np.ndarray:
        """C(q, q̇)q̇ + G."""
        z = np.zeros(self.n)
        return np.array(self.Y(q_full, dq_a, dq_a, z), float) @ pi


@dataclass(frozen=True)
class PlantParameters:
    """The plant as the perturbation ς sees it: π (n_π,), drive inertia
    ``armature`` (n,) kg | kg m², viscous ``damping`` (n,) N s/m | N m s/rad."""
    pi: np.ndarray
    armature: np.ndarray
    damping: np.ndarray

    @classmethod
    def default(cls, mech, *, pi=None, armature=None) -> PlantParameters:
        """The URDF's π, the declared drives' inertia and viscous friction
        (the defaults of :meth:`~prr_dyn.simulation.config.PlantConfig.default`)."""
        return cls(_pi0(mech.model) if pi is None else np.asarray(pi, float),
                   mech.drive_armature.copy() if armature is None else np.asarray(armature, float),
                   np.asarray(mech.drive_friction.viscous, float).copy())


def perturbation_signal(mech, reference, plant, model_pi=None, model_armature=None,
                        feedforward=None, dyn=None) -> np.ndarray:
    """ς(t_k) (N, n) along ``reference`` (module docstring): ``plant`` has
    ``pi``, ``armature``, ``damping`` (:class:`PlantParameters` or a
    PlantConfig); model: π (default the URDF's) and armature (default the
    plant's, the datasheet value); ``feedforward`` (N, n) the q̈^d the
    controller feeds forward (default ``reference.ddq``; the 1 kHz loop
    feeds the held-interval mean ``reference.ddq_hold``); ``dyn`` a
    :class:`Dynamics` of ``mech`` to reuse."""
    return perturbation_signals(mech, reference, [(plant, feedforward)], model_pi, model_armature,
                                dyn)[0]


def perturbation_signals(mech, reference, cases, model_pi=None, model_armature=None,
                         dyn=None) -> list:
    """[ς (N, n)] of :func:`perturbation_signal` for each (plant,
    feedforward) of ``cases``, in one pass over the reference (the model
    regressors at each sample are shared by every case)."""
    dyn = dyn or Dynamics(mech)
    pi_m = _pi0(mech.model) if model_pi is None else np.asarray(model_pi, float)
    outs = [np.zeros_like(reference.q) for _ in cases]
    accs = [reference.ddq if ff is None else np.asarray(ff, float) for _, ff in cases]
    arms = [plant.armature if model_armature is None else np.asarray(model_armature, float)
            for plant, _ in cases]
    for k in range(len(reference)):
        qf, dq = reference.q_full[k], reference.dq[k]
        Yh = dyn.inertia_regressors(qf)
        z = np.zeros(dyn.n)
        Yb = np.array(dyn.Y(qf, dq, dq, z), float)
        b_m = Yb @ pi_m
        H_m0 = np.einsum("ijk,k->ji", Yh, pi_m)
        for (plant, _), acc, arm_m, out in zip(cases, accs, arms, outs, strict=True):
            ddq = acc[k]
            Hp = np.einsum("ijk,k->ji", Yh, plant.pi) + np.diag(plant.armature)
            Hm = H_m0 + np.diag(arm_m)
            eta = Yb @ plant.pi - b_m + plant.damping * dq
            out[k] = np.linalg.solve(Hp, Hm @ ddq - eta) - ddq
    return outs


# --------------------------------------------------------------------------
# M* (6.84)
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class ParameterBox:
    """Bounds of the plant's physical parameters the robustness
    specification must cover: the thesis masses θ = (m_platform, m_link,
    m_bracket) (kg, :func:`prr_dyn.identification.parameters.thesis_set`) and the reflected
    drive inertia (kg, same on every joint), as (lower, upper) pairs.

    Default (a choice; the thesis gives no bounds): the masses between the
    initial estimate of ch. 5, θ̂(0) = (3.90, 0.32, 3.3) kg, and the true
    values with the ch. 5 payload (4.891 kg platform, 0.363, 3.512 kg); the
    drive inertia between half and twice the datasheet motor value
    J_m(2π/lead)² (the thesis gives the motor's rotor only: ball screw and
    coupling add an unknown inertia of the same order, and a smaller motor
    would halve it).
    """
    m_platform: tuple = (3.90, 4.891)
    m_link: tuple = (0.32, 0.363)
    m_bracket: tuple = (3.3, 3.512)
    armature_factor: tuple = (0.5, 2.0)

    def __post_init__(self):
        for k in ("m_platform", "m_link", "m_bracket", "armature_factor"):
            lo, hi = getattr(self, k)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
                raise InputValueError(f"parameter box {k} must be 0 < lower <= upper, got {(lo, hi)}")

    def vertices(self):
        """All 16 corners (θ (3,), armature factor)."""
        for a, b, c, f in itertools.product(self.m_platform, self.m_link, self.m_bracket,
                                            self.armature_factor):
            yield np.array([a, b, c]), f

    def parameter_set(self, mech):
        """θ → π: the thesis set (:func:`prr_dyn.identification.parameters.thesis_set`)."""
        return thesis_set(mech)

    def describe(self) -> dict:
        return {"parameters": {k: [float(x) for x in getattr(self, k)]
                               for k in ("m_platform", "m_link", "m_bracket")},
                "units": ["kg"] * 3, "armature_factor": [float(x) for x in self.armature_factor]}


@dataclass(frozen=True)
class MismatchBound:
    """L, U (extreme eigenvalues of H_p⁻¹Ĥ), M* (6.84), the bound 1/M* (6.85)
    and where each extreme occurs (pose (x, y, φ), θ, armature factor)."""
    L: float
    U: float
    M_star: float
    where_L: dict
    where_U: dict

    @property
    def bound(self) -> float:
        return np.inf if self.M_star == 0 else 1.0 / self.M_star


def workspace_poses(n_xy: int = 5, n_phi: int = 3):
    """The thesis's workspace: the square [0, 70] mm × [0, 70] mm at
    φ ∈ [40°, 50°] (docs/departures.md, "Numbers taken from the thesis"), as a grid."""
    xs = np.linspace(0.0, 0.07, n_xy)
    ph = np.deg2rad(np.linspace(40.0, 50.0, n_phi))
    return [np.array([x, y, p]) for x in xs for y in xs for p in ph]


def mismatch_bound(mech, box=None, poses=None, model_pi=None, model_armature=None,
                   configurations=None) -> MismatchBound:
    """L, U over the workspace sample and the box (default the thesis's
    :class:`ParameterBox`; any box with ``vertices()`` and
    ``parameter_set(mech)``, e.g. :class:`~.inputs.MassBox`).

    The workspace sample: closed ``configurations`` (q (nq,) each) with
    their task ``poses`` (for the report of where the extremes are), or,
    without configurations, ``poses`` (default :func:`workspace_poses`)
    closed by the generic inverse kinematics
    (:func:`prr_dyn.model.inverse_kinematics.solve`) from the neutral
    configuration.

    For a fixed direction x the ratio xᵀĤx / xᵀH_p(θ)x is a ratio of a fixed
    number and an affine function of θ (H_p is affine in θ and in the drive
    inertia), so its extremes over the box are at vertices: U and L are
    exact over the box (maxima over its vertices) and sampled over the
    workspace."""
    box = box or ParameterBox()
    if configurations is None:
        poses = workspace_poses() if poses is None else poses
        configurations = [inverse_kinematics.solve(mech, p, mech.neutral) for p in poses]
    elif poses is None or len(poses) != len(configurations):
        raise InputValueError("mismatch_bound: give one task pose per configuration")
    dyn = Dynamics(mech)
    pset = box.parameter_set(mech)
    pi_m = _pi0(mech.model) if model_pi is None else np.asarray(model_pi, float)
    arm0 = mech.drive_armature.copy()
    arm_m = arm0 if model_armature is None else np.asarray(model_armature, float)
    L, U = np.inf, -np.inf
    wL = wU = {}
    verts = list(box.vertices())
    for pose, qf in zip(poses, configurations, strict=True):
        Yh = dyn.inertia_regressors(qf)
        Hm = np.einsum("ijk,k->ji", Yh, pi_m) + np.diag(arm_m)
        for theta, f in verts:
            Hp = np.einsum("ijk,k->ji", Yh, pset.pi(theta)) + np.diag(f * arm0)
            ev = np.sort(np.linalg.eigvals(np.linalg.solve(Hp, Hm)).real)
            where = {"pose": np.asarray(pose).tolist(), "theta_kg": theta.tolist(), "armature_factor": f}
            if ev[0] < L:
                L, wL = float(ev[0]), where
            if ev[-1] > U:
                U, wU = float(ev[-1]), where
    return MismatchBound(L, U, max(1.0 - L, U - 1.0, 0.0), wL, wU)


def box_plants(mech, box=None, payload_pi=None) -> dict:
    """{name: PlantParameters} of the plants the robustness of a run is
    checked on: every vertex of ``box`` (θ of its parameter set, drive
    inertia f·J_datasheet; the declared damping) and, if given, the plant
    with the payload's π. Names: ``vertex(θ kg; f)`` and ``payload``."""
    box = box or ParameterBox()
    pset = box.parameter_set(mech)
    arm0 = mech.drive_armature.copy()
    out = {}
    for theta, f in box.vertices():
        name = "vertex(" + ", ".join(f"{x:g}" for x in theta) + f" kg; {f:g})"
        out[name] = PlantParameters.default(mech, pi=pset.pi(theta), armature=f * arm0)
    if payload_pi is not None:
        out["payload"] = PlantParameters.default(mech, pi=payload_pi)
    return out


def run_mismatch(mech, q_full, plant, model_pi=None, model_armature=None) -> tuple[float, float, float]:
    """(L, U, M*) of H_p⁻¹Ĥ along configurations ``q_full`` (N, nv) actually
    visited (e.g. a simulation), for a given plant: the perturbation gain the
    run really had."""
    dyn = Dynamics(mech)
    pi_m = _pi0(mech.model) if model_pi is None else np.asarray(model_pi, float)
    arm_m = plant.armature if model_armature is None else np.asarray(model_armature, float)
    L, U = np.inf, -np.inf
    for qf in q_full:
        Yh = dyn.inertia_regressors(qf)
        Hp = np.einsum("ijk,k->ji", Yh, plant.pi) + np.diag(plant.armature)
        Hm = np.einsum("ijk,k->ji", Yh, pi_m) + np.diag(arm_m)
        ev = np.linalg.eigvals(np.linalg.solve(Hp, Hm)).real
        L, U = min(L, ev.min()), max(U, ev.max())
    return float(L), float(U), float(max(1 - L, U - 1, 0.0))
