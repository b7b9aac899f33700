"""Task-space reference trajectories mapped to joint space (thesis ch. 4-6).

A path is a sequence of task poses (vertices; x, y in m, angles in rad) with
an optional dwell at each vertex reached. Each segment is a straight line in
the pose space, pose(s) = V_i + (s / L_i)(V_{i+1} − V_i), where s is the
*translational* arc length (m) and L_i = ‖(V_{i+1} − V_i)_position‖; the
angle follows in proportion. The limits v_max (m/s) and a_max (m/s²) apply
to ṡ and s̈, as the thesis states them ("the maximum velocity and
acceleration are set as 0.16 m/s and 80 m/s²"). A segment that only rotates
uses the angular limits instead (rad/s, rad/s²).

Profiles of s(t):

* ``"trapezoid"``: constant acceleration a_max to v_max, cruise, constant
  deceleration (triangular if v_max is not reached). s̈ is piecewise
  constant, so the jerk is unbounded at the switches. The thesis gives only
  v_max and a_max; this is its motion controller's profile.
* ``"jerk"`` (jerk-limited, "S-curve"): the trapezoid's s(t) averaged over a
  moving window of width T_j = a_max / j_max,
  s̃(t) = (1/T_j) ∫_{t−T_j}^{t} s(τ) dτ. Then ṡ̃ = (s(t) − s(t−T_j))/T_j ≤ v_max,
  s̈̃ = (ṡ(t) − ṡ(t−T_j))/T_j ≤ a_max and the jerk (s̈(t) − s̈(t−T_j))/T_j ≤ j_max;
  the segment lasts T_j longer and ends at the same point. Closed form
  (piecewise cubic), no iteration.

:func:`task_trajectory` samples the path at the controller's period;
:func:`to_joint_space` maps it through the inverse kinematics with
consistent q, q̇, q̈ (the latter two from the task Jacobian of the model,
ẋ = J_x q̇_a, ẍ = J_x q̈_a + J̇_x q̇_a, i.e. q̇ = J_p ẋ (4.7) with J_p = J_x⁻¹)
and returns a :class:`Reference`, the object the controllers read
(:mod:`prr_dyn.control.base`); :func:`check_joint_limits` checks its closed
configurations against the joints' limits. SI units throughout.

This module is the reference layer, below the controllers and the
simulator, which both read its :class:`Reference` and
:class:`ReferenceSample`; ``prr_dyn.simulation.trajectory`` is the same
module under its former name.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from prr_dyn.errors import InputValueError, SingularConfiguration, UnreachablePose
from prr_dyn.model.closure import SINGULARITY_THRESHOLD

__all__ = ["Profile", "trapezoid", "jerk_limited", "Segment", "TaskTrajectory",
           "task_trajectory", "Reference", "ReferenceSample", "to_joint_space",
           "constant_reference", "check_joint_limits"]


def _positive(x, name):
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise InputValueError(f"{name} must be a number, got {x!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise InputValueError(f"{name} must be > 0 and finite, got {x!r}")
    return v


# --------------------------------------------------------------------------
# scalar profiles
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Profile:
    """s(t) from 0 to ``length`` over [0, duration], at rest at both ends.

    kind "trapezoid" or "jerk"; t_acc: duration of the acceleration phase of
    the underlying trapezoid; t_j: averaging window (0 for the trapezoid).
    """
    kind: str
    length: float
    v_max: float
    a_max: float
    t_acc: float
    t_flat: float
    t_j: float

    @property
    def duration(self) -> float:
        return 2 * self.t_acc + self.t_flat + self.t_j

    # trapezoid pieces (t may be an array); s, sdot, sddot and S = ∫ s
    def _trap(self, t):
        t = np.asarray(t, float)
        a, ta, tf, L = self.a_max, self.t_acc, self.t_flat, self.length
        vp = a * ta
        T = 2 * ta + tf
        s = np.zeros_like(t)
        v = np.zeros_like(t)
        acc = np.zeros_like(t)
        S = np.zeros_like(t)
        s1 = 0.5 * a * ta ** 2                     # s at end of acceleration
        S1 = a * ta ** 3 / 6
        s2 = s1 + vp * tf                          # s at end of cruise
        S2 = S1 + s1 * tf + 0.5 * vp * tf ** 2
        S3 = S2 + s2 * ta + 0.5 * vp * ta ** 2 - a * ta ** 3 / 6
        m0 = (t > 0) & (t <= ta)
        m1 = (t > ta) & (t <= ta + tf)
        m2 = (t > ta + tf) & (t < T)
        m3 = t >= T
        u = t[m0]
        s[m0], v[m0], acc[m0], S[m0] = 0.5 * a * u ** 2, a * u, a, a * u ** 3 / 6
        u = t[m1] - ta
        s[m1], v[m1], acc[m1], S[m1] = s1 + vp * u, vp, 0.0, S1 + s1 * u + 0.5 * vp * u ** 2
        u = t[m2] - ta - tf
        s[m2] = s2 + vp * u - 0.5 * a * u ** 2
        v[m2] = vp - a * u
        acc[m2] = -a
        S[m2] = S2 + s2 * u + 0.5 * vp * u ** 2 - a * u ** 3 / 6
        u = t[m3] - T
        s[m3], v[m3], acc[m3], S[m3] = L, 0.0, 0.0, S3 + L * u
        return s, v, acc, S

    def evaluate(self, t):
        """(s, ṡ, s̈) at times t (s; arrays), clamped to [0, duration]."""
        t = np.asarray(t, float)
        if self.t_j == 0:
            s, v, a, _ = self._trap(t)
            return s, v, a
        tj = self.t_j
        s1, v1, a1, S1 = self._trap(t)
        s0, v0, a0, S0 = self._trap(t - tj)
        return (S1 - S0) / tj, (s1 - s0) / tj, (v1 - v0) / tj


def trapezoid(length: float, v_max: float, a_max: float) -> Profile:
    """Trapezoidal (triangular if v_max is not reached) profile over ``length``."""
    L = float(length)
    if not (np.isfinite(L) and L >= 0):
        raise InputValueError(f"segment length must be >= 0, got {length!r}")
    v, a = _positive(v_max, "v_max"), _positive(a_max, "a_max")
    if L == 0:
        return Profile("trapezoid", 0.0, v, a, 0.0, 0.0, 0.0)
    ta = v / a
    if a * ta ** 2 >= L:               # triangular: v_max not reached
        ta = np.sqrt(L / a)
        return Profile("trapezoid", L, v, a, float(ta), 0.0, 0.0)
    return Profile("trapezoid", L, v, a, ta, (L - a * ta ** 2) / v, 0.0)


def jerk_limited(length: float, v_max: float, a_max: float, j_max: float) -> Profile:
    """Jerk-limited profile: the trapezoid averaged over T_j = a_max / j_max
    (see the module docstring)."""
    p = trapezoid(length, v_max, a_max)
    tj = a_max / _positive(j_max, "j_max")
    return Profile("jerk", p.length, p.v_max, p.a_max, p.t_acc, p.t_flat, float(tj) if p.length else 0.0)


# --------------------------------------------------------------------------
# task-space paths
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Segment:
    start: np.ndarray
    end: np.ndarray
    profile: Profile
    t0: float               # start time (s)
    rotation_only: bool

    @property
    def t1(self) -> float:
        return self.t0 + self.profile.duration


@dataclass
class TaskTrajectory:
    """Sampled task-space reference: t (N,), x, dx, ddx (N, m); segments with
    their start times; the vertex arrival times; the limits it was built with."""
    t: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    ddx: np.ndarray
    segments: list
    arrivals: np.ndarray
    limits: dict = field(default_factory=dict)


def angle_rows(mech) -> list:
    """Indices of the angular task coordinates ("rx", "ry", "rz") of ``mech``."""
    return [i for i, c in enumerate(mech.task_coordinates) if c.startswith("r")]


def task_trajectory(vertices, *, v_max: float, a_max: float, dwell: float = 0.0,
                    duration: float | None = None, dt: float = 1e-3, profile: str = "trapezoid",
                    j_max: float | None = None, angle_rows=None, omega_max: float = 1.0,
                    alpha_max: float = 100.0) -> TaskTrajectory:
    """Straight segments through ``vertices`` (k × m poses, SI), each under
    the limits, with ``dwell`` (s) after each arrival, then at rest at the
    last vertex until ``duration`` (s; default: end of the last dwell).

    ``angle_rows``: indices of the angular coordinates (default none; pass
    :func:`angle_rows` of the mechanism); the path length and the limits are those
    of the other (position) coordinates. ``omega_max``/``alpha_max`` limit a
    pure rotation (rad/s, rad/s²). Sampled at t_k = k dt, k = 0 .. N-1 with
    t_{N-1} ≥ the end.
    """
    V = np.asarray(vertices, float)
    if V.ndim != 2 or V.shape[0] < 2 or not np.all(np.isfinite(V)):
        raise InputValueError(f"vertices must be a finite (k >= 2) × m array, got shape {V.shape}")
    dt = _positive(dt, "dt")
    if not (np.isfinite(dwell) and dwell >= 0):
        raise InputValueError(f"dwell must be >= 0 s, got {dwell!r}")
    if profile not in ("trapezoid", "jerk"):
        raise InputValueError(f"profile must be 'trapezoid' or 'jerk', got {profile!r}")
    if profile == "jerk" and j_max is None:
        raise InputValueError("profile 'jerk' needs j_max (m/s³)")
    m = V.shape[1]
    angles = np.zeros(m, bool)
    angles[list(angle_rows or [])] = True

    t_j = a_max / _positive(j_max, "j_max") if profile == "jerk" else 0.0

    def make(L, v, a):             # same smoothing window T_j for every segment
        return trapezoid(L, v, a) if profile == "trapezoid" else jerk_limited(L, v, a, a / t_j)

    segments, arrivals, t0 = [], [0.0], 0.0
    for i in range(V.shape[0] - 1):
        d = V[i + 1] - V[i]
        L = float(np.linalg.norm(d[~angles]))
        rot_only = L == 0 and bool(np.any(d[angles]))
        if rot_only:
            L = float(np.linalg.norm(d[angles]))
            prof = make(L, omega_max, alpha_max)
        else:
            prof = make(L, v_max, a_max)
        segments.append(Segment(V[i], V[i + 1], prof, t0, rot_only))
        t0 += prof.duration
        arrivals.append(t0)
        t0 += dwell
    end = t0
    if duration is not None:
        duration = _positive(duration, "duration")
        if duration < arrivals[-1] - 1e-12:
            raise InputValueError(f"duration {duration} s is shorter than the motion "
                                  f"({arrivals[-1]:.4f} s) under these limits")
        end = duration
    N = int(np.ceil(end / dt - 1e-9)) + 1
    t = np.arange(N) * dt
    x = np.repeat(V[-1][None, :], N, axis=0)
    dx = np.zeros((N, m))
    ddx = np.zeros((N, m))
    for k, seg in enumerate(segments):
        nxt = segments[k + 1].t0 if k + 1 < len(segments) else np.inf
        mask = (t >= seg.t0 - 1e-12) & (t < nxt - 1e-12)
        s, sd, sdd = seg.profile.evaluate(t[mask] - seg.t0)
        L = seg.profile.length
        u = (seg.end - seg.start) / L if L else np.zeros(m)
        x[mask] = seg.start + s[:, None] * u
        dx[mask] = sd[:, None] * u
        ddx[mask] = sdd[:, None] * u
    limits = {"v_max": v_max, "a_max": a_max, "dwell": dwell, "profile": profile,
              "j_max": j_max, "duration": float(t[-1])}
    return TaskTrajectory(t, x, dx, ddx, segments, np.array(arrivals), limits)


# --------------------------------------------------------------------------
# joint space
# --------------------------------------------------------------------------

class ReferenceSample:
    """One sample of the reference, as a controller reads it: index k, time
    t (s), desired joint q, dq, ddq (n,), task pose x, dx, ddx (m,), and
    J_p^d (n × m, q̇ = J_p ẋ (4.7)) at the desired pose; ``ddq_hold`` the
    mean desired acceleration over the hold interval [t_k, t_{k+1}),
    (q̇_d(t_{k+1}) − q̇_d(t_k))/Δt: the feed-forward acceleration that a
    zero-order-hold force must produce to follow q̇_d from sample to sample
    (it differs from q̈_d(t_k) wherever q̈_d jumps inside the interval, as
    at the trapezoid's switches). Views into the
    :class:`Reference`: do not modify. The simulator passes one object that
    it moves from sample to sample (:meth:`at`): a controller that keeps a
    sample for later must copy the arrays it needs."""
    __slots__ = ("ref", "k", "t", "q", "dq", "ddq", "ddq_hold", "x", "dx", "ddx", "Jp")

    def __init__(self, ref: Reference, k: int):
        self.ref = ref
        self.at(k)

    def at(self, k: int) -> ReferenceSample:
        r = self.ref
        self.k, self.t = k, r.t[k]
        self.q, self.dq, self.ddq = r.q[k], r.dq[k], r.ddq[k]
        self.ddq_hold = r.ddq_hold[k]
        self.x, self.dx, self.ddx = r.x[k], r.dx[k], r.ddx[k]
        self.Jp = r.Jp[k]
        return self


@dataclass
class Reference:
    """A joint-space reference with its task-space origin, sampled at dt.

    t (N,); q, dq, ddq (N, n) [m | rad and per s]; x, dx, ddx (N, m) task;
    Jp (N, n, m): J_p = J_x⁻¹ at the desired pose; q_full (N, nq) the closed
    configurations; task: the :class:`TaskTrajectory` (or None)."""
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    ddx: np.ndarray
    Jp: np.ndarray
    q_full: np.ndarray
    task: TaskTrajectory | None = None

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0

    @property
    def ddq_hold(self) -> np.ndarray:
        """(N, n): (q̇_d(t_{k+1}) − q̇_d(t_k))/Δt, 0 at the last sample."""
        if getattr(self, "_ddq_hold", None) is None:
            h = np.zeros_like(self.dq)
            if self.t.size > 1:
                h[:-1] = np.diff(self.dq, axis=0) / self.dt
            self._ddq_hold = h
        return self._ddq_hold

    def __len__(self) -> int:
        return self.t.size

    def head(self, k: int) -> Reference:
        """The first ``k`` samples (all of them if there are fewer) as a run
        on the whole reference sees them: the sampled arrays cut,
        ``ddq_hold`` that of the whole reference (the last kept sample's
        hold acceleration toward sample k, not 0), so a run on ``head(k)``
        is the first k samples of the whole run. (A cut that ends the
        experiment there is :func:`prr_dyn.sweep.execute.truncated`.)"""
        if not (isinstance(k, (int, np.integer)) and not isinstance(k, bool) and k >= 1):
            raise InputValueError(f"Reference.head: k must be an integer >= 1, got {k!r}")
        out = replace(self, **{f.name: getattr(self, f.name)[:k] for f in fields(self)
                               if f.name != "task"})
        out._ddq_hold = self.ddq_hold[:k]
        return out

    def sample(self, k: int) -> ReferenceSample:
        return ReferenceSample(self, k)


def to_joint_space(task: TaskTrajectory, mech, ik=None, *, compiled=None) -> Reference:
    """Map a :class:`TaskTrajectory` to joint space.

    q_a = ``ik(pose)`` (e.g. the P-R-R's analytic (4.4)); default: the
    generic Newton IK on the closure with the task fixed
    (:func:`prr_dyn.model.inverse_kinematics.solve`), warm-started sample to
    sample. Then
    q̇_a = J_x⁻¹ ẋ and q̈_a = J_x⁻¹ (ẍ − J̇_x q̇_a), with J_x and J̇_x q̇_a of
    the closed configuration (:mod:`prr_dyn.symbolic.step`), so that q, q̇, q̈
    are consistent to round-off. Raises :class:`UnreachablePose` /
    :class:`~prr_dyn.errors.SingularConfiguration` as the IK does.
    """
    from prr_dyn.model import inverse_kinematics
    from prr_dyn.symbolic.resources import resources
    res = resources(mech) if compiled is None else compiled
    closure, taskf = res.compiled.closure, res.step.task
    N, m, n = task.t.size, task.x.shape[1], mech.n
    if m != n:
        raise InputValueError(f"{mech.name}: task has {m} coordinates, the mechanism {n} actuated joints")
    q = np.zeros((N, n))
    dq = np.zeros((N, n))
    ddq = np.zeros((N, n))
    Jp = np.zeros((N, n, m))
    qf = np.zeros((N, mech.model.nq))
    guess = mech.neutral.copy()
    qa = mech.neutral[mech.idx_qa].copy()
    for k in range(N):
        if ik is not None:
            qa = np.asarray(ik(task.x[k]), float)
            full, _, ok = closure(qa, guess)
            if not ok[0]:
                raise UnreachablePose(f"{mech.name}: the closure does not converge at the pose "
                                      f"{task.x[k]} (t = {task.t[k]:.4f} s)")
            guess = full.copy()
        else:                          # closed by the IK (closure solve included)
            guess = inverse_kinematics.solve(mech, task.x[k], guess)
            qa = guess[mech.idx_qa].copy()
        pose, Jx, _ = taskf(guess, np.zeros(n))
        Jx = np.asarray(Jx)
        s = np.linalg.svd(Jx, compute_uv=False)
        if not s[-1] > SINGULARITY_THRESHOLD * s[0]:
            raise SingularConfiguration(f"{mech.name}: task Jacobian singular at the pose {task.x[k]} "
                                        f"(t = {task.t[k]:.4f} s, σ_min/σ_max = {s[-1] / s[0]:.2e})")
        J = np.linalg.inv(Jx)
        v = J @ task.dx[k]
        _, _, jd = taskf(guess, v)
        q[k], dq[k], ddq[k], Jp[k], qf[k] = qa, v, J @ (task.ddx[k] - jd), J, guess
    return Reference(task.t, q, dq, ddq, task.x, task.dx, task.ddx, Jp, qf, task)


def constant_reference(mech, q_a, N: int, dt: float = 1e-3) -> Reference:
    """Hold at q_a for N samples (task pose from the model): regulation runs."""
    from prr_dyn.symbolic.resources import resources
    res = resources(mech)
    full, _, _ = res.compiled.closure(np.asarray(q_a, float), mech.neutral)
    full = full.copy()
    pose, Jx, _ = res.step.task(full, np.zeros(mech.n))
    t = np.arange(N) * dt
    z = np.zeros((N, mech.n))

    def rep(a):
        return np.repeat(np.asarray(a, float)[None], N, axis=0)

    return Reference(t, rep(q_a), z, z.copy(), rep(pose), z.copy(), z.copy(),
                     rep(np.linalg.inv(Jx)), rep(full), None)


def check_joint_limits(mech, reference: Reference, name: str = "") -> None:
    """:class:`UnreachablePose` naming the joint and the time if the
    reference's closed configurations leave a joint's URDF limits (the
    workspace of the joints; infinite limits are not checked)."""
    lo, hi = mech.model.lowerPositionLimit, mech.model.upperPositionLimit
    Q = reference.q_full
    bad = (Q < lo[None, :] - 1e-12) | (Q > hi[None, :] + 1e-12)
    if bad.any():
        k, i = np.argwhere(bad)[0]
        joint = next(mech.model.names[j] for j in range(1, mech.model.njoints)
                     if mech.model.idx_qs[j] <= i < mech.model.idx_qs[j] + mech.model.nqs[j])
        raise UnreachablePose(f"{mech.name}: the path of {name!r} leaves the limits of joint "
                              f"{joint!r} at t = {reference.t[k]:.4f} s: {Q[k, i]:.6g} not in "
                              f"[{lo[i]:.6g}, {hi[i]:.6g}]")
