"""Cramér-Rao bounds of the mass parameters from encoder noise, and the
efficiency of batch least squares and of the online estimators against them.

**Data.** A closed-loop run records, at the samples t_k = k Δt, the encoder
readings y_k (n,) (m | rad) and the applied force τ_k (n,) (N | N m; the
drive holds it over [t_k, t_{k+1})). No q̈ and no filter state are needed:
the momentum form of (2.7) (the identity behind the prediction regressor of
the composite law (5.8), :mod:`prr_dyn.identification.regressor`),
τ = d/dt(p) − Cᵀq̇ + G with the momentum p = (H + A) q̇, A = diag(armature),
at the half-samples t_k − Δt/2 (velocity v_k = (y_k − y_{k−1})/Δt,
configuration (y_k + y_{k−1})/2 there: second-order accurate), reads per
half-sample step p_{k+1} − p_k = T_k − B_k π with the exact integral of the
held force T_k = Δt (τ_{k−1} + τ_k)/2 and the trapezoidal integral B_k of
Y_b (Y_b π = G − Cᵀq̇, Y_p π = H q̇: the compiled ``Y_momentum_bias``,
``Y_momentum``). Summed against a window w_k = sin²(π (k − a)/L), k = a … b
= a + L (zero at both ends; summation by parts moves the difference onto w):

    Z_j π = Σ_k w_k T_k + Σ_k Δw_k A v_k,    Z_j = Σ_k w_k B_k − Σ_k Δw_k Y_p,k

(Δw_k = w_k − w_{k−1}). For θ of a :class:`~prr_dyn.identification.parameters.ParameterSet`
(π = E θ + π_fixed) each window gives n equations A_j θ = b_j
(:func:`momentum_regression`; A_j in N s per set unit, b_j in N s | N m s).

**Noise model (units stated).** Each reading is y = q + n with n the
encoder's additive Gaussian noise of standard deviation ``noise_std`` σ_g
(m) plus the quantization error of resolution δ (m), taken as independent
and uniform (variance δ²/12: the 0.5-count noise dithers the quantizer),
so σ_y² = σ_g² + δ²/12 (m², per joint and sample; :func:`reading_variance`;
1.5 µm counts and 0.5-count noise: σ_y = 0.866 µm). It reaches a window
through the momenta: e_j = −Σ_k Δw_k H̃_k (n_k − n_{k−1})/Δt (N s | N m s,
H̃ = H + A of the model at the measured configuration), linear in the
readings' noise, reading i with the coefficient
G_i = (Δw_{i+1} H̃_{i+1} − Δw_i H̃_i)/Δt (kg/s), so the window's error is
Gaussian with covariance

    Σ_j = σ_y² Σ_i G_i G_iᵀ        ((N s)²)

and independent between windows that share no reading (consecutive windows
skip one half-sample, :func:`windows`). Left out: the noise through the
bias term Σ w_k B_k (C q̇ is small against H q̈, and the window averages
it), the dependence of H on the ~1 µm position noise, and the regressor
Z_j's own noise (errors in variables: a bias of order (noise/signal)²).

**Bound and estimator.** With Σ_j known, the Fisher information of θ in
the windows is I = Σ_j A_jᵀ Σ_j⁻¹ A_j (the run's trajectory, noise-free
regressors), the Cramér-Rao bound on the standard deviation of any
unbiased estimate of θ_i is √(I⁻¹)_ii (set units, kg for masses;
:func:`cramer_rao`), and weighted least squares with the weights Σ_j⁻¹
reaches it (Gauss-Markov; :func:`batch_least_squares`) up to the terms
left out, which the report measures (spread against bound, bias against
the 95 % interval of the mean).

SI units throughout.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import ClosureError, InputValueError

__all__ = ["MomentumData", "reading_variance", "windows", "momentum_regression", "cramer_rao",
           "batch_least_squares", "DEFAULT_WINDOW"]

#: Half-samples per window (0.2 s at 1 kHz). Longer windows carry more
#: information (a smaller bound) but a larger error of the neglected terms
#: (the trapezoidal bias integral, the Cᵀδv noise, the regressor's own
#: noise): on the multi-sine, noise-free readings give θ̂ − θ ≤ 0.05 g at
#: 0.2 s against a bound ≥ 0.3 g, ≤ 0.17 g at 0.4 s against ≥ 0.24 g
#: (tests/test_efficiency.py checks the first).
DEFAULT_WINDOW = 200


def reading_variance(sensors) -> float:
    """σ_y² = σ_g² + δ²/12 (m² | rad²) of one encoder reading (module
    docstring), from a :class:`~prr_dyn.model.encoders.SensorConfig`."""
    return float(sensors.noise_std) ** 2 + float(sensors.resolution) ** 2 / 12.0


def windows(n_half: int, window: int) -> np.ndarray:
    """(J, 2) half-sample indices (a, b) of consecutive windows over the
    half-samples 1 … ``n_half``, ``window`` apart, the next starting at
    b + 2 (so that no two windows share a reading)."""
    if not (isinstance(window, (int, np.integer)) and window >= 1):
        raise InputValueError(f"window must be an integer >= 1 half-samples, got {window!r}")
    starts = np.arange(1, n_half - window + 1, window + 2)
    if starts.size == 0:
        raise InputValueError(f"a run of {n_half} half-samples holds no window of {window}")
    return np.stack([starts, starts + window], axis=1)


@dataclass(frozen=True)
class MomentumData:
    """The window equations A θ = b of one run: ``A`` (J, n, p) (N s per
    set unit), ``b`` (J, n) (N s | N m s), ``cov`` (J, n, n) the Σ_j of
    the module docstring ((N s)²), ``windows`` (J, 2) half-sample indices."""
    A: np.ndarray
    b: np.ndarray
    cov: np.ndarray
    windows: np.ndarray


def momentum_regression(mech, pset, y, tau, dt: float, variance: float, *, window: int = DEFAULT_WINDOW,
                        q_guess=None, compiled=None) -> MomentumData:
    """The window equations of a run (module docstring).

    Parameters
    ----------
    mech : Mechanism
        The mechanism.
    pset : ParameterSet
        θ (without friction columns: the plant is taken frictionless).
    y : array_like, shape (N, n)
        Encoder readings (m | rad); the true q_a gives the noise-free regressors.
    tau : array_like, shape (N, n)
        Applied force (N | N m), held over [t_k, t_{k+1}).
    dt : float
        Sample period Δt (s).
    variance : float
        σ_y² (m² | rad²) of a reading (:func:`reading_variance`).
    window : int, optional
        Half-samples per window.
    q_guess : array_like, shape (N, nq), optional
        Warm start of the closure solve at each half-sample (e.g. the
        reference's configurations ``ref.q_full``; the solve, not the guess,
        gives the configuration); default the neutral configuration.
    compiled : CompiledFunctions, optional
        The closure and regressors; default ``resources(mech).compiled``.

    Returns
    -------
    MomentumData
    """
    from prr_dyn.symbolic.resources import resources
    if pset.has_friction:
        raise InputValueError(f"momentum_regression: {list(pset.names)} has friction columns; "
                              "the window equations are for a frictionless plant")
    y, tau = np.asarray(y, float), np.asarray(tau, float)
    n = mech.n
    if y.ndim != 2 or y.shape[1] != n or tau.shape != y.shape or not (
            np.all(np.isfinite(y)) and np.all(np.isfinite(tau))):
        raise InputValueError(f"readings {y.shape} and forces {tau.shape} must be finite (N, {n})")
    if not (np.isfinite(dt) and dt > 0 and np.isfinite(variance) and variance >= 0):
        raise InputValueError(f"dt must be > 0 s and the reading variance >= 0, got {dt!r}, {variance!r}")
    fast = (compiled or resources(mech).compiled).fast
    closure, Yp_f, Yb_f, hcg = (fast[k] for k in ("closure", "Y_momentum", "Y_momentum_bias", "hcg"))
    arm = np.asarray(mech.drive_armature, float)
    qm, v = 0.5 * (y[1:] + y[:-1]), np.diff(y, axis=0) / dt          # half-sample k at index k − 1
    M = len(v)
    guess = np.broadcast_to(mech.neutral, (M, mech.model.nq)) if q_guess is None else \
        np.asarray(q_guess, float)
    Yp_a, Yb_a, H = np.zeros((M, n, pset.E.shape[0])), np.zeros((M, n, pset.E.shape[0])), np.zeros((M, n, n))
    for k in range(M):
        q, _, ok = closure(qm[k], guess[min(k, len(guess) - 1)])
        if not ok:
            raise ClosureError(f"momentum_regression: the loop does not close at half-sample {k + 1}")
        Yp_a[k], Yb_a[k], H[k] = Yp_f(q, v[k]), Yb_f(q, v[k]), hcg(q, v[k])[0]
    H += np.diag(arm)                                                 # H̃_k = H_k + A
    # per half-sample k (array index k − 1 here): ∫τ and ∫Y_b over [t_k − Δt/2, t_k + Δt/2]
    T = 0.5 * dt * (tau[:-2] + tau[1:-1])                             # k = 1 … N−2
    B = 0.5 * dt * (Yb_a[:-1] + Yb_a[1:])
    w = windows(len(v) - 1, window)
    J = len(w)
    A = np.zeros((J, n, pset.size))
    rhs = np.zeros((J, n))
    cov = np.zeros((J, n, n))
    weight = np.sin(np.pi * np.arange(window + 1) / window) ** 2      # w_a … w_b, 0 at both ends
    dw = np.diff(weight, prepend=0.0)                                # Δw_k = w_k − w_{k−1}
    for j, (a, b) in enumerate(w - 1):
        sl = slice(a, b + 1)
        Z = np.einsum("k,kip->ip", weight, B[sl]) - np.einsum("k,kip->ip", dw, Yp_a[sl])
        A[j] = pset.regressor(Z)
        rhs[j] = weight @ T[sl] + arm * (dw @ v[sl]) - Z @ pset.pi_fixed
        # e = −Σ_k Δw_k H̃_k (n_k − n_{k−1})/Δt: reading i's coefficient G_i = (Δw_{i+1} H̃_{i+1} − Δw_i H̃_i)/Δt
        DH = np.concatenate([np.zeros((1, n, n)), dw[:, None, None] * H[sl], np.zeros((1, n, n))])
        G = (DH[1:] - DH[:-1]) / dt
        cov[j] = variance * np.einsum("kil,kml->im", G, G)
    return MomentumData(A, rhs, cov, w)


def cramer_rao(data: MomentumData) -> np.ndarray:
    """√(I⁻¹)_ii (set units): the Cramér-Rao bound on the standard deviation
    of each parameter from the windows of ``data`` (noise-free regressors:
    the run's true q_a as ``y``), I = Σ_j A_jᵀ Σ_j⁻¹ A_j."""
    info = np.einsum("jnp,jnm,jmq->pq", data.A, np.linalg.inv(data.cov), data.A)
    if not np.all(np.isfinite(info)) or np.linalg.eigvalsh(info)[0] <= 0:
        raise InputValueError("the information matrix is singular: the run does not excite every parameter")
    return np.sqrt(np.diag(np.linalg.inv(info)))


def batch_least_squares(data: MomentumData) -> np.ndarray:
    """θ̂ (set units): least squares of the window equations weighted by
    Σ_j⁻¹ (whitened by the Cholesky factor of each Σ_j)."""
    L = np.linalg.cholesky(np.linalg.inv(data.cov))                   # Σ⁻¹ = L Lᵀ
    Aw = np.einsum("jmn,jmp->jnp", L, data.A).reshape(-1, data.A.shape[2])
    bw = np.einsum("jmn,jm->jn", L, data.b).ravel()
    theta, *_ = np.linalg.lstsq(Aw, bw, rcond=None)
    return theta
