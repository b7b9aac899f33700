"""P-R-R specifics (thesis ch. 4, App. A): analytic inverse kinematics (4.4)
and the Jacobian J_p (4.7), with the geometry read from the loaded model.

This is the one place that knows the P-R-R's structure. It relies on the
naming of ``urdf/prr.urdf``: prismatic joints ``slider_i`` (guide ᾱ_i),
revolute joints ``elbow_i`` at B_i, the platform joint ``wrist_1`` of the
tree and the cut joints (loops) ``wrist_2``, ``wrist_3``, the task frame at
the platform centre P. The numbers (A_i, ᾱ_i, l, c_i, the assembly branch)
are measured on the model at its neutral configuration, so they are the
URDF's, never a second copy.

Conventions (SI, m and rad; 2-D cross product u × v = u_x v_y − u_y v_x):
a_i unit guide direction, B_i = A_i + q_i a_i, b_i = (C_i − B_i)/l,
C_i = P + R(φ) c_i, r_i = C_i − P.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from prr_dyn.errors import SingularConfiguration, UnreachablePose
from prr_dyn.model.state import as_vector

#: |a_i · b_i| below which the link is (numerically) perpendicular to its
#: guide: the IK root is double, J_p (4.7) unbounded (type-I singularity).
BRANCH_SINGULARITY = 1e-6


@dataclass(frozen=True)
class PRRGeometry:
    """Geometry of a P-R-R measured on its model (m, rad)."""
    A: np.ndarray          # guide origins (3×2), q_i = 0
    a: np.ndarray          # guide unit directions (3×2)
    l: np.ndarray          # link lengths B_i C_i (3,)
    c: np.ndarray          # platform joints in the platform frame (3×2)
    branch: np.ndarray     # σ_i = −sign(a_i·b_i) at neutral, q_i = M_i + σ_i √(l² − S_i²)
    q_min: np.ndarray      # joint limits (m)
    q_max: np.ndarray

    @property
    def platform_radius(self) -> float:
        """max ‖c_i‖ (m): the length that homogenizes J_p's rotation column."""
        return float(np.linalg.norm(self.c, axis=1).max())


def geometry(mech) -> PRRGeometry:
    """Measure the P-R-R geometry on ``mech`` at its neutral configuration."""
    model = mech.model
    model_data = model.createData()
    pin.framesForwardKinematics(model, model_data, mech.neutral)
    J = pin.computeJointJacobians(model, model_data, mech.neutral)
    A, a, B, C = [], [], [], []
    for k in (1, 2, 3):
        j = model.getJointId(f"slider_{k}")
        a_k = J[:2, model.idx_vs[j]]             # world direction of the guide (unit)
        A.append(model_data.oMi[j].translation[:2] - mech.neutral[model.idx_qs[j]] * a_k)
        a.append(a_k)
        B.append(model_data.oMi[model.getJointId(f"elbow_{k}")].translation[:2])
    C.append(model_data.oMi[model.getJointId("wrist_1")].translation[:2])
    for name in ("wrist_2", "wrist_3"):
        lf = next(lf for lf in mech.loop_frames if lf.name == name)
        C.append(model_data.oMf[lf.succ_frame].translation[:2])
    A, a, B, C = map(np.array, (A, a, B, C))
    P = model_data.oMf[mech.task_frame]
    c = (C - P.translation[:2]) @ P.rotation[:2, :2]
    b = C - B
    l = np.linalg.norm(b, axis=1)
    branch = -np.sign(np.einsum("ij,ij->i", a, b / l[:, None]))
    ids = [model.idx_qs[model.getJointId(f"slider_{k}")] for k in (1, 2, 3)]
    return PRRGeometry(A, a, l, c, branch, model.lowerPositionLimit[ids].copy(),
                       model.upperPositionLimit[ids].copy())


def _rotation(phi: float) -> np.ndarray:
    return np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])


def inverse_kinematics(geom: PRRGeometry, pose, check_limits: bool = True) -> np.ndarray:
    """q = (q_1, q_2, q_3) (m) of the pose (x, y, φ) (m, m, rad), (4.4)-(4.6):

        q_i = M_i + σ_i √(l² − S_i²),
        M_i = (C_i − A_i)·a_i,  S_i = (C_i − A_i) × a_i,

    on the assembly branch σ_i of the neutral configuration. Raises
    :class:`UnreachablePose` if l² − S_i² < 0 or a joint limit is exceeded,
    :class:`SingularConfiguration` at a double root (|a_i·b_i| < 1e-6).
    """
    x, y, phi = as_vector(pose, 3, "pose")
    C = np.array([x, y]) + geom.c @ _rotation(phi).T
    d = C - geom.A
    M = np.einsum("ij,ij->i", d, geom.a)
    S = d[:, 0] * geom.a[:, 1] - d[:, 1] * geom.a[:, 0]
    disc = geom.l ** 2 - S ** 2
    if np.any(disc < 0):
        i = int(np.argmin(disc))
        raise UnreachablePose(f"pose {pose} is out of reach of branch {i + 1}: the link "
                              f"({geom.l[i]:.4f} m) is {abs(S[i]):.4f} m short of the guide")
    root = np.sqrt(disc)
    if np.any(root < BRANCH_SINGULARITY * geom.l):
        i = int(np.argmin(root))
        raise SingularConfiguration(f"pose {pose}: link {i + 1} is perpendicular to its guide "
                                    "(double root of (4.4), type-I singularity)")
    q = M + geom.branch * root
    if check_limits and (np.any(q < geom.q_min) or np.any(q > geom.q_max)):
        i = int(np.argmax(np.maximum(geom.q_min - q, q - geom.q_max)))
        raise UnreachablePose(f"pose {pose} needs slider {i + 1} at {q[i] * 1e3:.2f} mm, outside "
                              f"[{geom.q_min[i] * 1e3:.1f}, {geom.q_max[i] * 1e3:.1f}] mm")
    return q


def jacobian_p(geom: PRRGeometry, pose, q=None) -> np.ndarray:
    """J_p with q̇ = J_p (ẋ, ẏ, φ̇) (4.7), row i

        [b_ix, b_iy, r_ix b_iy − r_iy b_ix] / (a_i·b_i),

    with the actual r_i = C_i − P (docs/departures.md §5: the printed (4.7)
    uses the normalized vector ē_i, which is wrong by the factor ‖r_i‖).
    Units: rows (1, 1, m/rad).
    """
    x, y, phi = as_vector(pose, 3, "pose")
    q = inverse_kinematics(geom, pose, check_limits=False) if q is None else as_vector(q, 3, "q")
    r = geom.c @ _rotation(phi).T
    C = np.array([x, y]) + r
    b = C - (geom.A + q[:, None] * geom.a)
    b /= np.linalg.norm(b, axis=1)[:, None]
    ab = np.einsum("ij,ij->i", geom.a, b)
    return np.column_stack([b[:, 0], b[:, 1], r[:, 0] * b[:, 1] - r[:, 1] * b[:, 0]]) / ab[:, None]


def homogenized_inverse_condition(geom: PRRGeometry, J_p: np.ndarray) -> float:
    """κ⁻¹ = σ_min/σ_max of J_p·diag(1, 1, 1/L), L = platform joint radius
    max‖c_i‖ (m): the task velocity is taken as (ẋ, ẏ, L φ̇), all in m/s, so
    the rotation column (m/rad) becomes dimensionless."""
    s = np.linalg.svd(J_p * np.array([1.0, 1.0, 1.0 / geom.platform_radius]), compute_uv=False)
    return float(s[-1] / s[0])


# --------------------------------------------------------------------------
# calibration errors of the built P-R-R (docs/calibration-errors.md)
# --------------------------------------------------------------------------

#: Tolerances (translation m, rotation rad) of the P-R-R's geometric
#: calibration errors, by name pattern of γ (:mod:`prr_dyn.model.geometry`;
#: the P-R-R is planar, so only dx, dy, rz are modelled). The thesis states
#: no tolerances; these are typical of a machined and assembled bench setup:
#:
#: * ``slider_i`` dx, dy ±0.1 mm: the guide's position on the base plate
#:   (dowel holes, ±0.1 mm) and, along the guide (dx), the encoder's home
#:   offset (reference mark found to within a tenth of a millimetre);
#: * ``slider_i`` rz ±0.05° (8.7e-4 rad): the guide angle ᾱ_i, a rail of
#:   ~0.4 m aligned to ±0.3 mm at its ends (atan(0.3/400) = 0.043°);
#: * ``elbow_i`` dx, dy ±0.1 mm: the joint B_i's bearing seat on the carriage;
#: * ``wrist_1``, ``wrist_2.pred``, ``wrist_3.pred`` dx, dy ±0.05 mm: the
#:   link length l (and its lateral offset), bore to bore on one machined part,
#:   held tighter than positions across an assembly;
#: * ``wrist_2.succ``, ``wrist_3.succ`` dx, dy ±0.1 mm: the platform joints
#:   C_2, C_3 relative to C_1 (three bearing seats on the platform).
#:
#: Rotations about the passive joints' own axes (elbow, wrist rz) are left
#: out: a passive joint's angle absorbs them exactly, they change nothing.
CALIBRATION_TOLERANCES = {
    "slider_*.d[xy]": (1e-4, 0.0),
    "slider_*.rz": (0.0, np.deg2rad(0.05)),
    "elbow_*.d[xy]": (1e-4, 0.0),
    "wrist_1.d[xy]": (5e-5, 0.0),
    "wrist_[23].pred.d[xy]": (5e-5, 0.0),
    "wrist_[23].succ.d[xy]": (1e-4, 0.0),
}


def calibration_errors(mech, rng, distribution: str = "uniform") -> np.ndarray:
    """One draw of the P-R-R's geometric calibration errors γ within
    :data:`CALIBRATION_TOLERANCES` (``rng``: a ``numpy.random.Generator``;
    ``distribution`` "uniform" or "gaussian", σ = tolerance/3, truncated),
    for :class:`~prr_dyn.simulation.simulator.PlantConfig` ``geometry``."""
    from prr_dyn.model import geometry
    return geometry.calibration_errors(mech, rng, which=CALIBRATION_TOLERANCES,
                                       distribution=distribution)
