"""Convex specifications of the C-S design (ch. 6.4) as functionals of a
closed loop; the robustness bound M* (6.84)-(6.85) they use is in
:mod:`.mismatch` (its names are importable from here too).

Every specification is φ(H̄) ≤ α with φ convex in the closed loop H̄ (6.1),
so that Jensen's inequality φ(Σλᵢ H̄ᵢ) ≤ Σλᵢ φ(H̄ᵢ) holds and the LP (6.6)
applies. Values are ratios or lengths (never dB, which is not convex); dB is
for display only.

The test signal (what the linear loop is driven by)
----------------------------------------------------
With the exact feedforward q̈^d of (6.21) the nominal loop tracks a consistent
reference (g = N r) exactly, for every sample and every combination (each
H̄ᵢ maps it to p = g and Σλᵢ = 1). The error therefore comes only from the
perturbation ς of (6.49): along the reference, to first order (e, v ≈ 0),

    ς(t) = (H_p⁻¹ Ĥ − I) q̈^d − H_p⁻¹ η,   η = (C_p − Ĉ) q̇^d + G_p − Ĝ + B q̇^d

(the explicit form of (6.47)-(6.48); the thesis's I − HĤ⁻¹ has its factors in
the wrong order), with the *plant*'s H_p, C_p, G_p and drive damping B and
the *controller model*'s Ĥ, Ĉ, Ĝ (:mod:`prr_dyn.simulation.simulator`'s defaults: the
model has the armature but not the damping). ς is a fixed signal of the
reference, so e = E ς with E = H̄_{qς} (:func:`samples.error_map`) is linear
in H̄. It is simulated exactly (first-order hold of ς between the 1 kHz
samples of the reference).

Specifications
--------------
* ``PPA`` (percent path accuracy, ch. 6.4): the platform position error
  through the *linearized* task map, Δx(t) = J_x(q^d(t)) e(t), J_x = J_p⁻¹
  (4.7), as a percentage of the commanded translation:
  φ_PPA = 100 · max_t ‖Δx_xy(t)‖₂ / ‖x_end − x_start‖₂  [%]. A maximum of
  norms of linear maps of H̄: convex.
* ``ST`` (settling, docs/departures.md §8): settling time is only quasi-convex;
  the convex form is "the error is within the band after T":
  φ_ST = max_{t ≥ t_f + T} ‖Δx_xy(t)‖₂ [m] ≤ band, t_f the end of the motion.
  The settling time in seconds (first time after t_f from which the error
  stays in the band) is reported for display.
* ``R`` (robustness, (6.85)): φ_R = ‖T*‖∞ (ratio; H∞ norm by the
  Hamiltonian level-set algorithm, :mod:`.hinf`) ≤ 1/M*, M* = max(1 − L, U − 1)
  (6.84), L, U the extreme eigenvalues of H_p⁻¹Ĥ over the workspace and the
  parameter box (:func:`mismatch_bound`). H_p⁻¹Ĥ is similar to the symmetric
  H_p^{-1/2} Ĥ H_p^{-1/2}: its eigenvalues are real and positive, and M* is
  exactly the gain of Δ = H_p⁻¹Ĥ − I in the H_p-weighted norm (the small-gain
  argument (6.73)-(6.78) holds in that norm).

What the continuous test signal leaves out (diagnostic, :func:`sampled_data_task_error`)
-----------------------------------------------------------------------------------------
The 1 kHz loop of :mod:`.controller` differs from the continuous loop above in
three ways, all linear and known in advance: the drive holds τ_k, hence
q̈^d_k, over [t_k, t_{k+1}) while the reference moves with the interval's
mean acceleration ā_k = (q̇^d_{k+1} − q̇^d_k)/Δt (on ``ch6-step`` the
80 m/s² trapezoid accelerates for 2 ms and ``Reference.ddq`` gives q̈^d_0 = 0,
q̈^d_1 = q̈^d_2 = 80: the feedforward is one sample late, 0.16 m/s · 1 ms
≈ 160 µm of joint error at t = 3 ms, before any feedback can act); ė is
v̂ − q̇^d with v̂ the low-passed backward difference of the reading, so the
estimator's lag on q̇^d enters as a known measurement error; and the
controller is K̄*'s Tustin discretization with a zero-order-held output.
:func:`sampled_data_task_error` simulates this exact sampled-data linear
loop (double integrator exact at the samples, estimator, K_d, the ς above
plus q̈^d_k − ā_k); it is not convex in the continuous H̄ (the Youla
combination is made in continuous time), so it is reported beside the
specifications, not used by the LP.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from prr_dyn.errors import InputValueError

from .hinf import hinf_norm
from .mismatch import (Dynamics, MismatchBound, ParameterBox, mismatch_bound, perturbation_signal,
                       run_mismatch, workspace_poses)
from .samples import T_star, error_map
from .statespace import StateSpace

__all__ = ["SPEC_NAMES", "SPEC_UNITS", "SpecProblem", "sampled_data_task_error", "sampled_data_values",
           "settling_time", "problem_for",
           # from .mismatch, importable from here too
           "Dynamics", "MismatchBound", "ParameterBox", "mismatch_bound", "perturbation_signal",
           "run_mismatch", "workspace_poses"]

SPEC_NAMES = ("PPA", "ST", "R")
SPEC_UNITS = {"PPA": "%", "ST": "m", "R": "ratio"}


# --------------------------------------------------------------------------
# the specifications
# --------------------------------------------------------------------------

@dataclass
class SpecProblem:
    """Everything the specifications of one experiment need.

    t (N,) s; varsigma (N, n) the test signal ς; J_task (N, 2, n): rows x, y of
    J_x = J_p⁻¹ at the desired configurations; translation (m) the commanded
    platform translation; t_f (s) end of the motion; settle_after T (s) and
    band (m) of ST; robustness bound 1/M*.
    """
    t: np.ndarray
    varsigma: np.ndarray
    J_task: np.ndarray
    translation: float
    t_f: float
    settle_after: float
    band: float
    r_bound: float
    ppa_bound: float
    mismatch: MismatchBound | None = None
    extra: dict = field(default_factory=dict)

    @property
    def bounds(self) -> dict:
        return {"PPA": self.ppa_bound, "ST": self.band, "R": self.r_bound}

    def task_error(self, cl: StateSpace, n: int) -> np.ndarray:
        """Δx_xy(t_k) (N, 2) of closed loop ``cl`` (linearized task map)."""
        e = error_map(cl, n).simulate(self.t, self.varsigma)
        return np.einsum("kij,kj->ki", self.J_task, e)

    def evaluate(self, cl: StateSpace, n: int) -> dict:
        """{"PPA", "ST", "R"} values plus display quantities."""
        dx = self.task_error(cl, n)
        err = np.linalg.norm(dx, axis=1)
        ppa = 100.0 * err.max() / self.translation
        after = self.t >= self.t_f + self.settle_after - 1e-12
        st = float(err[after].max()) if after.any() else 0.0
        h = hinf_norm(T_star(cl, n))
        return {"PPA": float(ppa), "ST": st, "R": h.value,
                "settling_time_s": settling_time(self.t, err, self.band, self.t_f),
                "R_dB": h.db, "R_frequency_rad_s": h.frequency,
                "max_task_error_m": float(err.max())}


def sampled_data_task_error(problem: "SpecProblem", Kd, alpha: float) -> np.ndarray:
    """Δx_xy(t_k) (N, 2) of the sampled-data linear loop (module docstring):
    discrete controller ``Kd`` (:class:`~.statespace.DiscreteStateSpace`,
    input (e_k, ė_k), output v_k, as :class:`~.controller.CSController` runs
    it), velocity estimator v̂_k = α v̂_{k−1} + (1 − α)(y_k − y_{k−1})/Δt
    (:class:`prr_dyn.control.base.VelocityEstimator`, α = exp(−2π f_c Δt)),
    started at rest on the first reading. Needs the reference samples of
    :func:`problem_for` (``problem.extra``: ``q``, ``dq``, ``ddq``).

    The controller feeds forward the held-interval mean acceleration
    ā_k = (q̇^d_{k+1} − q̇^d_k)/Δt and differences the error itself, so to
    first order the plant is q̈ = ā_k + v_k + ς_k on [t_k, t_{k+1}) (the
    (H_p⁻¹Ĥ − I) v term of (6.49) is second order). In error coordinates
    e = q − q^d, exactly at the samples:

        e_{k+1} = e_k + Δt ė_k + Δt²/2 (v_k + ς_k) − r_k,
        ė_{k+1} = ė_k + Δt (v_k + ς_k),

    r_k = q^d_{k+1} − q^d_k − (q̇^d_k + q̇^d_{k+1})Δt/2 (zero for
    piecewise-constant q̈^d with switches on samples), and the measured
    rate is the estimator applied to e, ė_meas = F(e)_k."""
    ex = problem.extra
    if not {"q", "dq", "ddq"} <= set(ex):
        raise InputValueError("sampled_data_task_error needs the reference in problem.extra "
                              "(build the problem with problem_for)")
    qd, dqd = ex["q"], ex["dq"]
    t = problem.t
    N, n = qd.shape
    dt = float(t[1] - t[0])
    if not (0 <= alpha < 1):
        raise InputValueError(f"estimator alpha must be in [0, 1), got {alpha!r}")
    g = (1.0 - alpha) / dt
    w = problem.varsigma[:-1]
    r = np.diff(qd, axis=0) - 0.5 * dt * (dqd[:-1] + dqd[1:])
    A, B, C, D = Kd.A, Kd.B, Kd.C, Kd.D
    x = np.zeros(Kd.nx)
    e, de = np.zeros(n), np.zeros(n)
    e_prev, ve = e.copy(), np.zeros(n)
    E = np.zeros((N, n))
    for k in range(N):
        E[k] = e
        if k:
            ve = alpha * ve + g * (e - e_prev)
        e_prev = e
        yy = np.concatenate([e, ve])
        v = C @ x + D @ yy
        x = A @ x + B @ yy
        if k == N - 1:
            break
        a = v + w[k]
        e = e + dt * de + 0.5 * dt * dt * a - r[k]
        de = de + dt * a
    return np.einsum("kij,kj->ki", problem.J_task, E)


def sampled_data_values(problem: "SpecProblem", Kd, alpha: float) -> dict:
    """PPA and ST (and the settling time) of :func:`sampled_data_task_error`."""
    err = np.linalg.norm(sampled_data_task_error(problem, Kd, alpha), axis=1)
    after = problem.t >= problem.t_f + problem.settle_after - 1e-12
    return {"PPA": 100.0 * float(err.max()) / problem.translation,
            "ST": float(err[after].max()) if after.any() else 0.0,
            "settling_time_s": settling_time(problem.t, err, problem.band, problem.t_f),
            "max_task_error_m": float(err.max())}


def settling_time(t, err, band, t_f) -> float:
    """Time after t_f from which ‖Δx‖ stays ≤ band (s; quasi-convex, for
    display); inf if it never settles within the horizon."""
    out = np.nonzero(err > band)[0]
    if out.size == 0:
        return 0.0
    last = out[-1]
    if last == len(t) - 1:
        return float("inf")
    return max(0.0, float(t[last + 1] - t_f))


def problem_for(setup, *, settle_after: float = 0.05, band: float = 5e-6, ppa_bound: float = 0.25,
                box: ParameterBox | None = None, r_bound: float | None = None) -> SpecProblem:
    """The :class:`SpecProblem` of an experiment setup
    (:func:`prr_dyn.thesis.experiments.setup`): ς from the setup's plant against the
    default controller model, J_x along the reference, M* over ``box``."""
    ref = setup.reference
    mech = setup.mech
    vs = perturbation_signal(mech, ref, setup.plant)
    J = np.linalg.inv(ref.Jp)[:, :2, :]
    moving = np.nonzero(np.abs(ref.dx).max(axis=1) > 0)[0]
    t_f = float(ref.t[moving[-1] + 1]) if moving.size and moving[-1] + 1 < len(ref) else float(ref.t[-1])
    trans = float(np.linalg.norm(ref.x[-1, :2] - ref.x[0, :2]))
    if trans <= 0:
        raise InputValueError("the experiment does not translate the platform: PPA is undefined")
    mb = None
    if r_bound is None:
        mb = mismatch_bound(mech, box)
        r_bound = mb.bound
    return SpecProblem(ref.t.copy(), vs, J, trans, t_f, settle_after, band, float(r_bound),
                       ppa_bound, mb, extra={"q": ref.q.copy(), "dq": ref.dq.copy(),
                                             "ddq": ref.ddq.copy()})
