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

All model queries run on the compiled functions of
:func:`prr_dyn.simulation.simulator.resources` (SI units: kg, m, N).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["Dynamics", "perturbation_signal", "ParameterBox", "MismatchBound", "workspace_poses",
           "mismatch_bound", "box_plants", "run_mismatch"]


# --------------------------------------------------------------------------
# model queries on the compiled functions of prr_dyn.simulation.simulator
# --------------------------------------------------------------------------

class Dynamics:
    """H(q; π), C(q, q̇; π)q̇ + G(q; π) of a mechanism for any π, from the
    compiled Slotine-Li regressor Y (Y π = H u̇ + C(q, q̇)u + G), at closed
    configurations q (nv,). Inertias exclude the armature (added by callers)."""

    def __init__(self, mech):
        from prr_dyn.simulation.simulator import resources
        self.mech = mech
        self.res = resources(mech)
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


def perturbation_signal(mech, reference, plant, model_pi=None, model_armature=None,
                        feedforward=None) -> np.ndarray:
    """ς(t_k) (N, n) along ``reference`` (module docstring): plant =
    :class:`prr_dyn.simulation.simulator.PlantConfig`; model: π (default the URDF's)
    and armature (default the plant's, the datasheet value); ``feedforward``
    (N, n) the q̈^d the controller feeds forward (default ``reference.ddq``;
    the 1 kHz loop feeds the held-interval mean ``reference.ddq_hold``)."""
    from prr_dyn.identification.parameters import _pi0
    dyn = Dynamics(mech)
    pi_m = _pi0(mech.model) if model_pi is None else np.asarray(model_pi, float)
    arm_m = plant.armature if model_armature is None else np.asarray(model_armature, float)
    out = np.zeros_like(reference.q)
    acc = reference.ddq if feedforward is None else np.asarray(feedforward, float)
    for k in range(len(reference)):
        qf, dq, ddq = reference.q_full[k], reference.dq[k], acc[k]
        Yh = dyn.inertia_regressors(qf)
        Hp = np.einsum("ijk,k->ji", Yh, plant.pi) + np.diag(plant.armature)
        Hm = np.einsum("ijk,k->ji", Yh, pi_m) + np.diag(arm_m)
        eta = dyn.bias(qf, dq, plant.pi) - dyn.bias(qf, dq, pi_m) + plant.damping * dq
        out[k] = np.linalg.solve(Hp, Hm @ ddq - eta) - ddq
    return out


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


def mismatch_bound(mech, box: ParameterBox | None = None, poses=None, model_pi=None,
                   model_armature=None) -> MismatchBound:
    """L, U over ``poses`` (default :func:`workspace_poses`) and the box.

    For a fixed direction x the ratio xᵀĤx / xᵀH_p(θ)x is a ratio of a fixed
    number and an affine function of θ (H_p is affine in θ and in the drive
    inertia), so its extremes over the box are at vertices: U and L are
    exact over the box (maxima over the 16 vertices) and sampled over the
    workspace."""
    from prr_dyn.identification.parameters import _pi0, thesis_set
    from prr_dyn.simulation.simulator import drive_armature
    from prr_dyn.thesis import prr
    box = box or ParameterBox()
    dyn = Dynamics(mech)
    pset = thesis_set(mech)
    pi_m = _pi0(mech.model) if model_pi is None else np.asarray(model_pi, float)
    arm0 = drive_armature(mech)
    arm_m = arm0 if model_armature is None else np.asarray(model_armature, float)
    geom = prr.geometry(mech)
    poses = workspace_poses() if poses is None else poses
    L, U = np.inf, -np.inf
    wL = wU = {}
    verts = list(box.vertices())
    guess = mech.neutral
    from prr_dyn.model import closure
    for pose in poses:
        qa = prr.inverse_kinematics(geom, pose)
        qf = closure.solve(mech, mech.data, qa, guess)
        Yh = dyn.inertia_regressors(qf)
        Hm = np.einsum("ijk,k->ji", Yh, pi_m) + np.diag(arm_m)
        for theta, f in verts:
            Hp = np.einsum("ijk,k->ji", Yh, pset.pi(theta)) + np.diag(f * arm0)
            ev = np.sort(np.linalg.eigvals(np.linalg.solve(Hp, Hm)).real)
            where = {"pose": pose.tolist(), "theta_kg": theta.tolist(), "armature_factor": f}
            if ev[0] < L:
                L, wL = float(ev[0]), where
            if ev[-1] > U:
                U, wU = float(ev[-1]), where
    return MismatchBound(L, U, max(1.0 - L, U - 1.0, 0.0), wL, wU)


def box_plants(mech, box: ParameterBox | None = None, payload_pi=None) -> dict:
    """{name: PlantConfig} of the plants the robustness of a run is checked
    on: every vertex of ``box`` (masses θ, drive inertia f·J_datasheet; the
    default damping and force limits) and, if given, the plant with the
    payload's π. Names: ``vertex(θ kg; f)`` and ``payload``."""
    from prr_dyn.identification.parameters import thesis_set
    from prr_dyn.simulation.simulator import PlantConfig, drive_armature
    box = box or ParameterBox()
    pset = thesis_set(mech)
    arm0 = drive_armature(mech)
    out = {}
    for theta, f in box.vertices():
        name = "vertex(" + ", ".join(f"{x:g}" for x in theta) + f" kg; {f:g})"
        out[name] = PlantConfig.default(mech, pi=pset.pi(theta), armature=f * arm0)
    if payload_pi is not None:
        out["payload"] = PlantConfig.default(mech, pi=payload_pi)
    return out


def run_mismatch(mech, q_full, plant, model_pi=None, model_armature=None) -> tuple[float, float, float]:
    """(L, U, M*) of H_p⁻¹Ĥ along configurations ``q_full`` (N, nv) actually
    visited (e.g. a simulation), for a given plant: the perturbation gain the
    run really had."""
    from prr_dyn.identification.parameters import _pi0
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
