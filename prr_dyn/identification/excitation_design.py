"""Design of an exciting Fourier trajectory by optimization (CasADi Opti + Ipopt).

Decision variables: the 2(K−1) free Fourier coefficients per task
coordinate of :meth:`~prr_dyn.identification.excitation.FourierTrajectory.at_rest`
(the trajectory starts and ends at rest at the given pose by construction).
At N samples t_k = kT/N of one period (the trajectory is periodic, so more
periods only multiply W):

* the pose x_k, ẋ_k, ẍ_k are linear in the coefficients;
* the closed configuration q_k solves [Φ_r(q); x(q) − x_k] = 0 (the closure
  (2.6) and the task pose) by a CasADi Newton rootfinder, whose sensitivities
  come from the implicit-function theorem; then q̇_a = J_x⁻¹ẋ,
  q̈_a = J_x⁻¹(ẍ − J̇_x q̇_a) (4.7) with the task Jacobian of
  :mod:`prr_dyn.symbolic.step`;
* Ỹ_k = [Y(q_k, q̇_a, q̈_a) E, friction columns] diag(s) (2.7) with the
  π-regressor of :mod:`prr_dyn.symbolic.reduced`, and W = Σ_k Ỹ_kᵀỸ_k
  (:mod:`prr_dyn.identification.excitation`).

Criterion: maximize λ_min(W), through the smooth power mean
μ_q(W) = (Σ_i λ_i^{−q})^{−1/q} = trace(W^{−q})^{−1/q}, q = 2^d
(:data:`POWER_DOUBLINGS` d = 3: q = 8), which brackets it,
μ_q ≤ λ_min ≤ p^{1/q} μ_q (p parameters: within a factor 1.36 for p = 12),
and is differentiable where λ_min is not (a repeated smallest eigenvalue);
minimized as log trace((λ₀W⁻¹)^q) (λ₀ = λ_min at the start, for scale).
Maximizing λ_min exactly (t with W − tI = LLᵀ, L a lifted Cholesky factor)
did not converge in 300 Ipopt iterations here. ``criterion="a-optimal"``
(q = 1) minimizes trace W⁻¹ instead, the sum of the squared relative
Cramér-Rao deviations over σ².

Constraints at every sample, with ``margin`` (relative) inside each limit:
‖ẋ_pos‖ ≤ v_max, ‖ẍ_pos‖ ≤ a_max, ‖ẋ_ang‖ ≤ ω_max, ‖ẍ_ang‖ ≤ α_max, the task
box, the URDF joint limits of every finite-limited coordinate of q_k, and
the distance from singularity: β = log|det J_h| − n log‖J_h‖_F ≥
log(min_conditioning), J_h the homogenized task Jacobian
(:func:`~prr_dyn.identification.excitation.conditioning_scales`). Since
|det J_h| = ∏σ_i ≤ σ_min σ_max^{n−1} and σ_max ≤ ‖J_h‖_F, e^β ≤ σ_min/σ_max:
a smooth bound that guarantees the conditioning. Between the samples the
full-rate reference is checked afterwards
(:func:`~prr_dyn.identification.excitation.check_reference`).

Ipopt with a limited-memory Hessian; start: random coefficients (``seed``)
scaled to half the limits.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from prr_dyn.errors import InputValueError, UnreachablePose
from prr_dyn.symbolic import reduced, step

from . import excitation as ex

__all__ = ["Design", "design", "log_power_trace", "DEFAULT_HARMONICS", "DEFAULT_SAMPLES",
           "POWER_DOUBLINGS"]

#: Harmonics K and samples N per period of the default design: K = 6 over a
#: 1 s period reaches 6 Hz (the multi-sine's terms go up to 6.1 Hz; masses
#: need accelerations, a ≤ v_max·ω_K under the speed limit);
#: 3 × 2 × 5 = 30 free coefficients for a planar task. N = 200 (5 ms) puts
#: 33 samples in a period of the highest harmonic.
DEFAULT_HARMONICS = 6
DEFAULT_SAMPLES = 200

#: q = 2^d of the power-mean criterion (module docstring).
POWER_DOUBLINGS = 3


@dataclass(frozen=True)
class Design:
    """The result: ``trajectory`` (FourierTrajectory), λ_min of W on the design
    grid scaled to ``reference_samples`` samples (N²), Ipopt's ``status`` and
    ``iterations``, the wall time ``seconds``, the ``scale`` s and ``names`` of θ."""
    trajectory: ex.FourierTrajectory
    lambda_min: float
    status: str
    iterations: int
    seconds: float
    scale: np.ndarray
    names: tuple


def log_power_trace(W, doublings: int):
    """log trace(W^(−q)), q = 2^doublings (CasADi MX or DM W, p × p, positive
    definite): minimizing it maximizes the power mean
    μ_q = trace(W^(−q))^(−1/q), μ_q ≤ λ_min(W) ≤ p^(1/q) μ_q."""
    M = ca.solve(W, ca.DM.eye(W.shape[0]) if isinstance(W, ca.DM) else ca.MX.eye(W.shape[0]))
    for _ in range(doublings):
        M = ca.mtimes(M, M)
    return ca.log(ca.trace(M))


def _symbolic(mech, pset, friction, scale):
    """(ik, sample): ik(q_guess, x) -> q the closed configuration at pose x;
    sample(q, dx, ddx) -> (Ỹᵀ Ỹ, β) at one sample."""
    funcs = reduced.reduced_functions(mech)
    task = step.step_functions(mech, funcs).task
    nv, n = mech.model.nv, mech.n
    q, x = ca.SX.sym("q", nv), ca.SX.sym("x", n)
    rows = [int(r) for r in funcs.rows]
    pose = task(q, ca.DM.zeros(n))[0]
    g = ca.Function("ik_residual", [q, x], [ca.vertcat(funcs.phi(q)[rows], pose - x)])
    ik = ca.rootfinder("ik", "newton", g, {"abstol": 1e-12, "max_iter": 30, "error_on_fail": False})
    dx, ddx = ca.SX.sym("dx", n), ca.SX.sym("ddx", n)
    Jx = task(q, ca.DM.zeros(n))[1]
    dqa = ca.solve(Jx, dx)
    ddqa = ca.solve(Jx, ddx - task(q, dqa)[2])
    Y = ca.horzcat(ca.mtimes(funcs.Y(q, dqa, ddqa), ca.DM(pset.E)), ex.friction_columns(dqa, friction))
    Yt = ca.mtimes(Y, ca.diag(ca.DM(scale)))
    r, c = ex.conditioning_scales(mech)
    Jh = ca.mtimes(ca.mtimes(ca.diag(ca.DM(r)), Jx), ca.diag(ca.DM(1.0 / c)))
    beta = 0.5 * ca.log(ca.det(Jh) ** 2) - n * ca.log(ca.norm_fro(Jh))
    sample = ca.Function("sample", [q, dx, ddx], [ca.cse(ca.mtimes(Yt.T, Yt)), beta],
                         ["q", "dx", "ddx"], ["WtW", "beta"])
    return ik, sample


def _guesses(mech, ik, X):
    """Closed configurations along the poses X (m, N), warm-started sample to sample."""
    from prr_dyn.model import inverse_kinematics
    q = inverse_kinematics.solve(mech, X[:, 0], mech.neutral)
    Q = np.zeros((mech.model.nv, X.shape[1]))
    for k in range(X.shape[1]):
        q = np.array(ik(q, X[:, k])).ravel()
        Q[:, k] = q
    if not np.all(np.isfinite(Q)):
        raise UnreachablePose(f"{mech.name}: the closure does not converge along the start trajectory")
    return Q


def _peaks(P, a, b, ang):
    """Largest translational / angular norms of a P-product (numpy)."""
    z = a @ P[0] + b @ P[1]

    def n(m):
        return np.linalg.norm(z[m], axis=0).max() if m.any() else 0.0

    return n(~ang), n(ang)


def _start(rng, mech, limits, start, basis, K, margin):
    """Random free coefficients scaled so that the peaks are half the limits."""
    m = start.size
    ang = np.array([c.startswith("r") for c in mech.task_coordinates])
    af, bf = rng.normal(size=(m, K - 1)), rng.normal(size=(m, K - 1))
    a, b = ex.FourierTrajectory.complete(af, bf)
    ratio = _rate_ratios(basis, a, b, ang, limits)
    if limits.lower is not None:
        d = a @ basis[0][0] + b @ basis[0][1]
        room = np.minimum(start - np.asarray(limits.lower), np.asarray(limits.upper) - start)
        if np.any(room <= 0):
            raise UnreachablePose(f"the start pose {start} is not inside the task box "
                                  f"[{limits.lower}, {limits.upper}]")
        ratio.append((np.abs(d).max(axis=1) / room).max())
    f = 0.5 * (1 - margin) / max(ratio)
    return af * f, bf * f


def _rate_ratios(basis, a, b, ang, limits) -> list:
    """Peak speed and acceleration of the coefficients (a, b) over their
    limits (linear and angular rows apart): [v/v_max, ω/ω_max, a/a_max, α/α_max]."""
    ratio = []
    for P, (lp, la) in ((basis[1], (limits.v_max, limits.omega_max)),
                        (basis[2], (limits.a_max, limits.alpha_max))):
        pv, pa = _peaks(P, a, b, ang)
        ratio += [pv / lp, pa / la]
    return ratio


def _inside(mech, limits, start, basis, af, bf, margin):
    """(af, bf) scaled down about the start pose (if needed) so that the
    velocity, acceleration and box constraints hold on the grid: they scale
    linearly, so an unconverged last iterate still gives a feasible design."""
    a, b = ex.FourierTrajectory.complete(af, bf)
    ang = np.array([c.startswith("r") for c in mech.task_coordinates])
    ratio = [1.0] + _rate_ratios(basis, a, b, ang, limits)
    if limits.lower is not None:
        d = a @ basis[0][0] + b @ basis[0][1]
        lo, hi = np.asarray(limits.lower) - start, np.asarray(limits.upper) - start
        ratio += [(d.min(axis=1) / lo).max(), (d.max(axis=1) / hi).max()]
    f = min(1.0, (1 - margin / 2) / max(ratio))
    return af * f, bf * f


def design(mech, pset, limits: ex.Limits, start, *, period: float = 1.0,
           harmonics: int = DEFAULT_HARMONICS, samples: int = DEFAULT_SAMPLES, periods: int = 6,
           reference_samples: int | None = None, friction=None, scale=None, seed: int = 0,
           max_iter: int = 300, margin: float = 0.02, criterion: str = "lambda_min",
           init=None, verbose: bool = False) -> Design:
    """Maximize λ_min of W (module docstring) over the Fourier coefficients.

    ``start`` x_s (m,) the pose (m, rad) where the trajectory starts and
    ends at rest; ``period`` T (s), ``harmonics`` K ≥ 2, ``samples`` N per
    period, ``periods`` of the result; ``reference_samples`` the sample count
    λ_min is reported for (default that of a 1 kHz reference, periods·T/1 ms);
    ``friction`` the declared friction (v_s, ε; default the mechanism's),
    ``scale`` s (default :func:`~prr_dyn.identification.excitation.parameter_scale`);
    ``criterion`` "lambda_min" or "a-optimal" (module docstring); ``init`` a FourierTrajectory to
    start from (default random, ``seed``). An unconverged solve keeps
    Ipopt's last iterate, scaled into the limits (:func:`_inside`).
    Raises :class:`UnreachablePose` if the start pose is outside the box or
    the closure fails on the start trajectory, :class:`InputValueError` for
    bad sizes."""
    t0 = time.perf_counter()
    friction = friction or ex.declared_friction(mech)
    s = ex.parameter_scale(mech, pset, friction) if scale is None else np.asarray(scale, float)
    start = np.asarray(start, float)
    n, p = mech.n, s.size
    if start.shape != (len(mech.task_coordinates),) or not np.all(np.isfinite(start)):
        raise InputValueError(f"start must be a finite pose of {len(mech.task_coordinates)} "
                              f"coordinates ({' '.join(mech.task_coordinates)}), got {start}")
    if not (isinstance(harmonics, int) and harmonics >= 2 and isinstance(samples, int)
            and samples >= 4 * harmonics):
        raise InputValueError(f"need harmonics >= 2 and samples >= 4 harmonics, got {harmonics}, {samples}")
    if criterion not in ("lambda_min", "a-optimal"):
        raise InputValueError(f"criterion must be 'lambda_min' or 'a-optimal', got {criterion!r}")
    if not 0 <= margin < 1:
        raise InputValueError(f"margin must be in [0, 1), got {margin}")
    K, N = harmonics, samples
    T = ex._positive(period, "period")
    basis = ex.FourierTrajectory.basis(np.arange(N) * T / N, K, 2 * np.pi / T)
    rng = np.random.default_rng(seed)
    if init is None:
        af0, bf0 = _start(rng, mech, limits, start, basis, K, margin)
    elif init.a.shape != (n, K) or not np.allclose(init.start, start) or init.period != T:
        raise InputValueError(f"init must be a FourierTrajectory from {start} with {K} harmonics "
                              f"and period {T} s, got {init.a.shape[1]} harmonics, period {init.period} s")
    else:
        af0, bf0 = init.a[:, :-1], init.b[:, :-1]
    ik, sample = _symbolic(mech, pset, friction, s)

    opti = ca.Opti()
    af, bf = opti.variable(n, K - 1), opti.variable(n, K - 1)
    a, b = ex.FourierTrajectory.complete(af, bf)
    X, DX, DDX = (ca.mtimes(a, ca.DM(Pa)) + ca.mtimes(b, ca.DM(Pb)) for Pa, Pb in basis)
    X = X + ca.repmat(ca.DM(start), 1, N)
    a0, b0 = ex.FourierTrajectory.complete(af0, bf0)
    Q0 = _guesses(mech, ik, start[:, None] + a0 @ basis[0][0] + b0 @ basis[0][1])
    Q = ik.map(N)(ca.DM(Q0), X)
    WtW, beta = sample.map(N)(Q, DX, DDX)
    W = ca.mtimes(WtW, ca.repmat(ca.DM.eye(p), N, 1))
    W0 = np.array(ca.Function("W0", [af, bf], [W])(af0, bf0))
    ang = [j for j, c in enumerate(mech.task_coordinates) if c.startswith("r")]
    pos = [j for j in range(n) if j not in ang]
    k = 1 - margin
    for Z, lp, la in ((DX, limits.v_max, limits.omega_max), (DDX, limits.a_max, limits.alpha_max)):
        for rows, lim in ((pos, lp), (ang, la)):
            if rows:
                opti.subject_to(ca.sum1(Z[rows, :] ** 2) <= (k * lim) ** 2)
    if limits.lower is not None:
        lo = start - k * (start - np.asarray(limits.lower))
        hi = start + k * (np.asarray(limits.upper) - start)
        opti.subject_to(opti.bounded(ca.repmat(ca.DM(lo), 1, N), X, ca.repmat(ca.DM(hi), 1, N)))
    qlo, qhi = mech.model.lowerPositionLimit, mech.model.upperPositionLimit
    for i in np.flatnonzero(np.isfinite(qlo) & np.isfinite(qhi) & (qhi - qlo < 1e10)):
        opti.subject_to(opti.bounded(qlo[i], Q[int(i), :], qhi[i]))
    opti.subject_to(beta >= np.log(limits.min_conditioning))
    opti.set_initial(af, af0)
    opti.set_initial(bf, bf0)
    lam0 = np.linalg.eigvalsh(W0)[0]
    if not lam0 > 0:
        raise InputValueError("the start trajectory does not excite every parameter (W singular); "
                              "try another seed or init")
    opti.minimize(log_power_trace(W / lam0, POWER_DOUBLINGS if criterion == "lambda_min" else 0))
    opti.solver("ipopt", {"print_time": False},
                {"hessian_approximation": "limited-memory", "max_iter": int(max_iter),
                 "print_level": 5 if verbose else 0, "sb": "yes", "tol": 1e-6})
    try:
        sol = opti.solve()
        status = sol.stats()["return_status"]
        stats = sol.stats()
        getv = sol.value
    except RuntimeError:                    # not converged: keep Ipopt's last iterate if feasible
        stats = opti.stats()
        status = stats["return_status"]
        getv = opti.debug.value
    af1, bf1 = _inside(mech, limits, start, basis, np.atleast_2d(getv(af)), np.atleast_2d(getv(bf)), margin)
    traj = ex.FourierTrajectory.at_rest(start, af1, bf1, T, periods)
    Wd = np.array(ca.Function("W", [af, bf], [W])(traj.a[:, :-1], traj.b[:, :-1]))
    n_ref = reference_samples or int(round(periods * T / 1e-3)) + 1
    return Design(traj, float(np.linalg.eigvalsh(Wd)[0]) * n_ref / N, status,
                  int(stats.get("iter_count", -1)), time.perf_counter() - t0, s,
                  tuple(pset.names) + ex.friction_names(mech))
