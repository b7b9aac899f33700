"""Exciting trajectories: a Fourier series in the workspace and the
information matrix of the parameters it excites (thesis §5.3, persistent
excitation; Theorem 2 needs it for θ̂ → θ).

Trajectory (Swevers et al.'s form), per task coordinate j (m or rad), one
fundamental ω = 2π/T (T the period, s), K harmonics ω_k = kω::

    x_j(t) = c_j + Σ_k (a_jk/ω_k) sin(ω_k t) − (b_jk/ω_k) cos(ω_k t)
    ẋ_j(t) =       Σ_k  a_jk cos(ω_k t) + b_jk sin(ω_k t)
    ẍ_j(t) =       Σ_k −a_jk ω_k sin(ω_k t) + b_jk ω_k cos(ω_k t)

a, b in m/s (rad/s for an angle). It is periodic, so it starts and ends
every period at the same state; it starts *at rest at the pose* x_s
(ẋ = ẍ = 0 at t = 0, hence at t = T, 2T, ...) by construction:
c_j = x_s,j + Σ_k b_jk/ω_k, a_jK = −Σ_{k<K} a_jk, b_jK = −Σ_{k<K} k b_jk / K
(:meth:`FourierTrajectory.at_rest`: 2(K−1) free coefficients per
coordinate). It lives in the task coordinates ``mech.task_coordinates``
(the workspace), where the experiments' limits are stated: v_max (m/s) and
a_max (m/s²) bound the norm of the translational velocity and acceleration,
ω_max, α_max (rad/s, rad/s²) the angular ones (:class:`Limits`).

Information matrix, for θ = the experiment's mass parameters (a
:class:`~prr_dyn.identification.parameters.ParameterSet`, columns Y E) and
the drive friction (b, F_c, F_s) of every actuated joint (columns of
:func:`~prr_dyn.model.friction.friction_basis`, :func:`friction_columns`),
τ = Y_θ θ + τ_fixed (2.7), over the samples k of a reference::

    W = Σ_k Ỹ_kᵀ Ỹ_k,      Ỹ = Y_θ diag(s)

with s the parameter scale (:func:`parameter_scale`: the nominal masses and
reference friction coefficients), so that W is in N² per (relative
parameter)²: λ_min(W) is the smallest sum of squared force changes that a
unit relative change of the parameters can cause. With independent force
noise of standard deviation σ (N | N m) per joint and sample, least squares
has the covariance σ² W⁻¹ (Cramér-Rao), so the relative standard deviation
of θ_i is σ √(W⁻¹)_ii (:func:`information`).

The optimization that chooses a, b is :mod:`prr_dyn.identification.excitation_design`.
SI units throughout.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from prr_dyn.errors import InputValueError, SingularConfiguration, UnreachablePose
from prr_dyn.model.friction import BASIS_NAMES, DriveFriction, friction_basis
from prr_dyn.reference import trajectory
from prr_dyn.reference.trajectory import check_joint_limits
from prr_dyn.symbolic.resources import resources

__all__ = ["FourierTrajectory", "Limits", "Information", "friction_columns", "friction_names",
           "declared_friction", "parameter_scale", "information", "reference_peaks",
           "check_reference", "fourier_reference", "exciting_reference", "conditioning_scales",
           "DEFAULT_TORQUE_NOISE", "FRICTION_FORCE_FRACTION", "SHIPPED"]

#: σ (N | N m) of the force noise per joint and sample in the Cramér-Rao
#: numbers: 1 N, about 0.03 % of the P-R-R drives' 4000 N limit (a stated
#: value for comparing trajectories, not a measured one).
DEFAULT_TORQUE_NOISE = 1.0

#: Coulomb and static friction scale where none is declared: this fraction
#: of the joint's URDF effort limit (40 N on the P-R-R's 4000 N sliders).
FRICTION_FORCE_FRACTION = 0.01

#: The designed P-R-R trajectory shipped with prr-dyn
#: (``python scripts/design_excitation.py --write`` made it).
SHIPPED = Path(__file__).resolve().parent.parent / "thesis" / "prr_excitation.json"


def _positive(x, name):
    v = float(x)
    if not (np.isfinite(v) and v > 0):
        raise InputValueError(f"{name} must be > 0 and finite, got {x!r}")
    return v


@dataclass(frozen=True)
class Limits:
    """Velocity and acceleration limits of a trajectory (:mod:`prr_dyn.reference.trajectory`'s
    meaning): v_max (m/s), a_max (m/s²) on the norm of the translational
    rows, omega_max (rad/s), alpha_max (rad/s²) on the norm of the angular
    rows; ``lower``/``upper`` an optional task box (m, rad; None: no box);
    ``min_conditioning`` the least σ_min/σ_max of the homogenized task
    Jacobian (:func:`conditioning_scales`), the distance from singularity."""
    v_max: float
    a_max: float
    omega_max: float
    alpha_max: float
    lower: tuple | None = None
    upper: tuple | None = None
    min_conditioning: float = 0.01

    def __post_init__(self):
        for k in ("v_max", "a_max", "omega_max", "alpha_max", "min_conditioning"):
            _positive(getattr(self, k), k)
        if (self.lower is None) != (self.upper is None):
            raise InputValueError("give both lower and upper of the task box, or neither")
        if self.lower is not None and not np.all(np.asarray(self.lower) < np.asarray(self.upper)):
            raise InputValueError(f"task box lower {self.lower} must be below upper {self.upper}")

    @classmethod
    def of(cls, experiment, **kw) -> Limits:
        """The limits of an :class:`~prr_dyn.simulation.experiment.Experiment`."""
        return cls(experiment.v_max, experiment.a_max, experiment.omega_max, experiment.alpha_max, **kw)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}


def _mm(A, B):
    return ca.mtimes(A, B) if isinstance(A, (ca.SX, ca.MX)) or isinstance(B, (ca.SX, ca.MX)) else A @ B


def _hcat(*xs):
    return ca.horzcat(*xs) if any(isinstance(x, (ca.SX, ca.MX)) for x in xs) else np.hstack(xs)


@dataclass(frozen=True)
class FourierTrajectory:
    """x(t) of the module docstring: ``start`` x_s (m,), ``a``, ``b`` (m, K)
    (m/s | rad/s), ``period`` T (s), ``periods`` repetitions."""
    start: np.ndarray
    a: np.ndarray
    b: np.ndarray
    period: float
    periods: int = 1

    @staticmethod
    def complete(a_free, b_free):
        """(a, b) (m, K) from the free coefficients (m, K−1): the last
        harmonic makes ẋ(0) = Σa = 0 and ẍ(0) = ω Σ k b_k = 0. numpy or CasADi."""
        K = b_free.shape[1] + 1
        k = np.arange(1, K)
        aK = -_mm(a_free, np.ones((K - 1, 1)))
        bK = -_mm(b_free, k.reshape(-1, 1).astype(float)) / K
        return _hcat(a_free, aK), _hcat(b_free, bK)

    @classmethod
    def at_rest(cls, start, a_free, b_free, period: float, periods: int = 1) -> FourierTrajectory:
        a, b = cls.complete(np.atleast_2d(np.asarray(a_free, float)), np.atleast_2d(np.asarray(b_free, float)))
        return cls(np.asarray(start, float), a, b, float(period), int(periods))

    def __post_init__(self):
        _positive(self.period, "period")
        a, b, x = np.asarray(self.a), np.asarray(self.b), np.asarray(self.start)
        if a.ndim != 2 or a.shape != b.shape or x.shape != (a.shape[0],) \
                or not np.all(np.isfinite(np.concatenate([a.ravel(), b.ravel(), x]))):
            raise InputValueError(f"Fourier coefficients a {a.shape}, b {b.shape} and start {x.shape} "
                                  "must be finite, a and b (m, K), start (m,)")
        if not (isinstance(self.periods, (int, np.integer)) and self.periods >= 1):
            raise InputValueError(f"periods must be an integer >= 1, got {self.periods!r}")
        x0, v0, a0 = self.evaluate(np.zeros(1))
        scale = np.abs(a).sum() + np.abs(b).sum() + 1.0
        if np.abs(v0).max() > 1e-12 * scale or np.abs(a0).max() > 1e-12 * scale * self.omega * a.shape[1]:
            raise InputValueError("the Fourier trajectory does not start at rest: ẋ(0) = "
                                  f"{v0.ravel()}, ẍ(0) = {a0.ravel()} (use FourierTrajectory.at_rest)")

    @property
    def omega(self) -> float:
        return 2 * np.pi / self.period

    @property
    def duration(self) -> float:
        return self.period * self.periods

    @staticmethod
    def basis(t, K: int, omega: float):
        """Matrices (K, N) so that x − x_s = a Px_a + b Px_b, ẋ = a Pv_a + b Pv_b,
        ẍ = a Pa_a + b Pa_b at the times t (N,)."""
        w = omega * np.arange(1, K + 1)[:, None]
        s, c = np.sin(w * np.asarray(t, float)[None, :]), np.cos(w * np.asarray(t, float)[None, :])
        return (s / w, (1 - c) / w), (c, s), (-w * s, w * c)

    def evaluate(self, t):
        """x, ẋ, ẍ (m, N) at times t (N,) (s)."""
        P = self.basis(t, self.a.shape[1], self.omega)
        x0 = np.asarray(self.start, float)[:, None]
        return tuple((x0 if i == 0 else 0) + self.a @ Pa + self.b @ Pb for i, (Pa, Pb) in enumerate(P))

    def to_dict(self) -> dict:
        return {"start": self.start.tolist(), "a": self.a.tolist(), "b": self.b.tolist(),
                "period": self.period, "periods": self.periods}

    @classmethod
    def from_dict(cls, d: dict, periods: int | None = None) -> FourierTrajectory:
        return cls(np.array(d["start"], float), np.array(d["a"], float), np.array(d["b"], float),
                   float(d["period"]), int(d["periods"] if periods is None else periods))


# --------------------------------------------------------------------------
# parameters: masses + friction
# --------------------------------------------------------------------------

def declared_friction(mech) -> DriveFriction:
    """The mechanism's declared drive friction (``mech.drive_friction``), or
    none (:meth:`DriveFriction.none`) where it declares none."""
    f = getattr(mech, "drive_friction", None)
    return f if f is not None else DriveFriction.none(mech.n)


def friction_columns(dq_a, friction: DriveFriction):
    """The friction part of Y_θ (n, 3n), numpy or CasADi: the force of joint
    i is row i, its coefficients (b_i, F_c,i, F_s,i) columns 3i..3i+2, the
    basis [v_i, s_i(1 − e_i), s_i e_i] of :func:`friction_basis`. (To be
    replaced by the friction ParameterSet's columns once it exists.)"""
    n = friction.n
    B = friction_basis(dq_a, friction.stribeck_velocity, friction.smoothing)
    if isinstance(B, (ca.SX, ca.MX)):
        out = ca.SX(n, 3 * n) if isinstance(B, ca.SX) else ca.MX(n, 3 * n)
        for i in range(n):
            out[i, 3 * i:3 * i + 3] = B[i, :]
        return out
    out = np.zeros((n, 3 * n))
    for i in range(n):
        out[i, 3 * i:3 * i + 3] = B[i]
    return out


def friction_names(mech) -> tuple:
    """``<actuated joint>.<viscous|coulomb|static>`` in :func:`friction_columns`' order."""
    return tuple(f"{j}.{c}" for j in mech.actuated_joints for c in BASIS_NAMES)


def parameter_scale(mech, pset, friction: DriveFriction | None = None) -> np.ndarray:
    """s (p,): |nominal| of each mass parameter, then per actuated joint the
    reference friction (b, F_c, F_s): the declared coefficient where it is
    > 0; else b = the URDF transmission's damping (N s/m | N m s/rad) and
    F_c = F_s = :data:`FRICTION_FORCE_FRACTION` × the URDF effort limit
    (1 N | N m where there is none). A scale, not an estimate."""
    friction = friction or declared_friction(mech)
    effort = np.asarray(mech.model.effortLimit, float)[mech.idx_a]
    force = np.where(effort > 0, FRICTION_FORCE_FRACTION * effort, 1.0)
    damping = np.asarray(getattr(mech, "drive_damping", np.zeros(mech.n)), float)
    fallback = np.stack([np.where(damping > 0, damping, 1.0), force, force], axis=-1)
    coeff = friction.coefficients
    masses = np.abs(np.asarray(pset.nominal, float))
    if np.any(masses <= 0):
        raise InputValueError(f"parameter set {list(pset.names)}: a nominal value is 0; it has no scale")
    return np.concatenate([masses, np.where(coeff > 0, coeff, fallback).ravel()])


def conditioning_scales(mech):
    """(row, column) scales of the homogenized task Jacobian diag(row) J_x diag(1/column):
    angular task rows and revolute actuated columns times the characteristic
    length L (m), so that metres and radians compare."""
    L = mech.characteristic_length
    rows = np.array([L if c.startswith("r") else 1.0 for c in mech.task_coordinates])
    cols = np.where(mech.revolute_v[mech.idx_a], L, 1.0)
    return rows, cols


@dataclass(frozen=True)
class Information:
    """The information matrix W (p, p) of ``names`` (scale ``scale``), its
    λ_min (N²), condition number, the relative standard deviations σ√(W⁻¹)_ii
    of the parameters at force noise ``noise`` (N | N m), ``samples``."""
    names: tuple
    W: np.ndarray
    scale: np.ndarray
    noise: float
    samples: int

    @property
    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvalsh(self.W)

    @property
    def lambda_min(self) -> float:
        return float(self.eigenvalues[0])

    @property
    def condition_number(self) -> float:
        e = self.eigenvalues
        return float(e[-1] / e[0]) if e[0] > 0 else float("inf")

    @property
    def relative_std(self) -> np.ndarray:
        if not self.lambda_min > 0:
            return np.full(len(self.names), np.inf)
        return self.noise * np.sqrt(np.diag(np.linalg.inv(self.W)))


def information(mech, ref, pset, *, friction: DriveFriction | None = None, scale=None,
                noise: float = DEFAULT_TORQUE_NOISE, compiled=None) -> Information:
    """W (module docstring) of any :class:`~prr_dyn.reference.trajectory.Reference`
    over all its samples, with the compiled π-regressor Y (2.7) at the
    reference's closed configurations ``ref.q_full``, q̇_a, q̈_a."""
    friction = friction or declared_friction(mech)
    s = parameter_scale(mech, pset, friction) if scale is None else np.asarray(scale, float)
    Yf = (compiled or resources(mech).compiled).fast["Y"]
    p = s.size
    W = np.zeros((p, p))
    for k in range(len(ref)):
        Yt = np.hstack([pset.regressor(Yf(ref.q_full[k], ref.dq[k], ref.ddq[k])),
                        friction_columns(ref.dq[k], friction)]) * s
        W += Yt.T @ Yt
    if not np.all(np.isfinite(W)):
        raise InputValueError("the information matrix holds NaN or inf: the reference is not finite")
    return Information(tuple(pset.names) + friction_names(mech), W, s, _positive(noise, "noise"), len(ref))


# --------------------------------------------------------------------------
# references: build, measure, check
# --------------------------------------------------------------------------

def reference_peaks(mech, ref) -> dict:
    """Largest translational / angular speed and acceleration (norms, SI) of a
    reference and its least σ_min/σ_max of the homogenized task Jacobian."""
    ang = np.array([c.startswith("r") for c in mech.task_coordinates])
    rows, cols = conditioning_scales(mech)
    Jh = cols[None, :, None] * ref.Jp / rows[None, None, :]       # (J_h)⁻¹: same σ ratio
    sv = np.linalg.svd(Jh, compute_uv=False)

    def norm(z: np.ndarray, m: np.ndarray) -> float:
        return float(np.linalg.norm(z[:, m], axis=1).max()) if m.any() else 0.0

    return {"v": norm(ref.dx, ~ang), "a": norm(ref.ddx, ~ang), "omega": norm(ref.dx, ang),
            "alpha": norm(ref.ddx, ang), "conditioning": float((sv[:, -1] / sv[:, 0]).min())}


def check_reference(mech, ref, limits: Limits, name: str = "excitation") -> dict:
    """The peaks of :func:`reference_peaks`, after checking them against
    ``limits``: :class:`InputValueError` naming the limit exceeded,
    :class:`UnreachablePose` for the task box or a joint limit,
    :class:`SingularConfiguration` below ``limits.min_conditioning``."""
    peaks = reference_peaks(mech, ref)
    for key, lim, unit in (("v", "v_max", "m/s"), ("a", "a_max", "m/s²"),
                           ("omega", "omega_max", "rad/s"), ("alpha", "alpha_max", "rad/s²")):
        if peaks[key] > getattr(limits, lim) * (1 + 1e-9):
            raise InputValueError(f"{name}: peak {key} {peaks[key]:.6g} {unit} exceeds {lim} "
                                  f"{getattr(limits, lim):.6g} {unit}")
    if limits.lower is not None:
        lo, hi = np.asarray(limits.lower), np.asarray(limits.upper)
        bad = (ref.x < lo) | (ref.x > hi)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise UnreachablePose(f"{name}: task coordinate {mech.task_coordinates[j]!r} = "
                                  f"{ref.x[k, j]:.6g} leaves the box [{lo[j]:.6g}, {hi[j]:.6g}] "
                                  f"at t = {ref.t[k]:.4f} s")
    check_joint_limits(mech, ref, name)
    if peaks["conditioning"] < limits.min_conditioning:
        raise SingularConfiguration(f"{name}: the task Jacobian's σ_min/σ_max falls to "
                                    f"{peaks['conditioning']:.3g} < {limits.min_conditioning:g}")
    return peaks


def fourier_reference(mech, traj: FourierTrajectory, *, dt: float = 1e-3, ik=None):
    """The :class:`~prr_dyn.reference.trajectory.Reference` of ``traj``
    sampled every ``dt`` over its periods (through ``ik``, default the
    generic IK, :func:`~prr_dyn.reference.trajectory.to_joint_space`)."""
    N = int(round(traj.duration / _positive(dt, "dt"))) + 1
    t = np.arange(N) * dt
    x, dx, ddx = (z.T.copy() for z in traj.evaluate(t))
    task = trajectory.TaskTrajectory(t, x, dx, ddx, [], np.array([0.0]),
                                     {"profile": "fourier", "duration": float(t[-1]),
                                      "period": traj.period, "harmonics": traj.a.shape[1]})
    return trajectory.to_joint_space(task, mech, ik)


def load_design(path: Path = SHIPPED) -> dict:
    """A designed trajectory written by ``scripts/design_excitation.py --write``."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise InputValueError(f"cannot read the excitation design {str(path)!r}: {exc}") from None


def exciting_reference(mech, design=None, *, periods: int | None = None, dt: float = 1e-3, ik=None):
    """The designed exciting trajectory as a Reference, in one call.

    ``design``: a :class:`FourierTrajectory`, a dict of
    :func:`load_design`, or None for the shipped P-R-R design (refused,
    :class:`InputValueError`, on another mechanism: design one with
    :func:`prr_dyn.identification.excitation_design.design`). ``periods``
    overrides the repetitions (6 periods of 1 s shipped: 6 s, as the
    multi-sine); ``ik`` pose → q_a (default the generic IK; the P-R-R's
    analytic (4.4): ``thesis.experiments.prr_inverse_kinematics(mech)``).
    A design with recorded limits is checked against them
    (:func:`check_reference`: the mechanism it is used on may differ)."""
    if design is None:
        design = load_design()
        if design.get("model") != mech.name or tuple(design.get("task_coordinates", ())) != \
                tuple(mech.task_coordinates):
            raise InputValueError(f"{mech.name}: the shipped excitation design is for the built-in "
                                  "P-R-R; design one for this mechanism (excitation_design.design)")
    limits = Limits(**{k: tuple(v) if isinstance(v, list) else v for k, v in design["limits"].items()}) \
        if isinstance(design, dict) and "limits" in design else None
    if isinstance(design, dict):
        design = FourierTrajectory.from_dict(design["trajectory"] if "trajectory" in design else design,
                                             periods)
    elif periods is not None:
        design = FourierTrajectory(design.start, design.a, design.b, design.period, periods)
    ref = fourier_reference(mech, design, dt=dt, ik=ik)
    if limits is not None:
        check_reference(mech, ref, limits, "the excitation design")
    return ref
