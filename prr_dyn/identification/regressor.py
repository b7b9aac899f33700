"""The filtered regressor of the composite adaptive law (docs/departures.md §4, §9).

The adaptive synchronized law (5.7)-(5.10), in the implementable composite
form of Slotine & Li (1989), needs two regressors:

* the tracking term, Y(q, q̇, ū, dū/dt) θ = H dū/dt + C(q, q̇) ū + G: the
  Slotine-Li regressor ``Y_slotine_li`` of :mod:`prr_dyn.symbolic.reduced`;
* the prediction term, a *filtered* torque-prediction error W θ̂ − τ_f, where
  W and τ_f are the regressor and the applied force passed through the same
  stable low-pass filter (F(s) = λ/(s + λ) below; order m further down), so
  that no q̈ is needed.

The second is built from the momentum form of (2.7): since Ḣ = C + Cᵀ
(property (i) of ch. 2, exact for the Christoffel C used here),

    τ = H q̈ + C q̇ + G = d/dt(H q̇) − Cᵀq̇ + G = d/dt(Y_p θ) + Y_b θ

with Y_p θ = H q̇ (``Y_momentum``) and Y_b θ = G − Cᵀq̇
(``Y_momentum_bias``). Filtering, F(s)·s = λ(1 − F(s)), gives

    τ_f = F[τ] = W θ,   W = λ (Y_p − F[Y_p]) + F[Y_b]

exactly in continuous time when the state of F[Y_p] starts at Y_p(0) and
the others at 0 (then Wθ and τ_f solve the same ODE from the same value).
:class:`FilteredRegressor` discretizes F by the trapezoidal (Tustin) rule at
the controller's sample time; the identity then holds to O(Δt²) for smooth
signals (tests/test_symbolic_filtered.py measures the order). The
regressors are those of π; for physical parameters use
``ParameterSet.regressor(W)`` and subtract ``W π_fixed`` from τ_f
(:mod:`prr_dyn.identification.parameters`).

**Order m (default 2).** F_m(s) = (λ/(s + λ))^m, a cascade of m
first-order stages, keeps the identity: F_m(s)·s = λ(F_{m−1}(s) − F_m(s))
(for m = 2: λ²s/(s+λ)² = λ[λ/(s+λ) − λ²/(s+λ)²]), so

    τ_f = F_m[τ] = W θ,   W = λ (F_{m−1}[Y_p] − F_m[Y_p]) + F_m[Y_b]

with every stage on Y_p started at Y_p(0) (then F_m[s x] has no start
transient) and the others at 0. *Why second order.* In the controller Y_p
is H v of the *differenced encoder reading*, v = (y_k − y_{k−1})/Δt, so the
encoder signal reaches W through F_m(s) s²: for m = 1 its gain λω grows up
to the Nyquist rate (≈ 1.6·10⁵ s⁻² at λ = 50 s⁻¹, 1 kHz), and quantization
and noise (1.5 µm) make a W noise of several newtons, correlated with the
force the feedback derives from the same readings, an errors-in-variables
bias; for m = 2 the gain is bounded by λ² (2.5·10³ s⁻²). The bias each
order leaves on a ch5-quad run: docs/identification.md, "Why the estimates
drifted".

**Drive friction.** With friction f(q̇) = Φ(q̇) F θ in the plant
(:mod:`prr_dyn.identification.friction`) the momentum form reads
τ = d/dt(H q̇) − Cᵀq̇ + G + Φ(q̇) F θ: friction is algebraic in q̇, no time
derivative, so its columns join the bias part, Y_b θ → (Y_b E + Φ(q̇) F) θ,
and are filtered with it: W = λ(Y_p − F[Y_p]) + F[Y_b + Φ F], with the
*measured* velocity (the plant's friction acts at the plant's velocity).
tests/test_friction_estimation.py checks W θ = τ_f to O(Δt²) with friction.
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["FilteredRegressor", "tustin_cascade", "FILTER_ORDERS", "DEFAULT_FILTER_ORDER"]

#: orders m of the prediction filter F_m(s) = (λ/(s + λ))^m
FILTER_ORDERS = (1, 2)
#: the default order: 2 (the module docstring, "Why second order")
DEFAULT_FILTER_ORDER = 2


def tustin_cascade(z, x, x_prev, a, b) -> list:
    """One Tustin step z_j ← a z_j + b (u_j + u_j,prev) of the filter stages
    z (list of m) on input x: stage j's input u_j is stage j−1's output, now
    and one sample ago (u_1 = x, x_prev). Arithmetic only, so the Python
    reference and the compiled law (CasADi symbols) run the same code."""
    out = []
    for zj in z:
        nj = a * zj + b * (x + x_prev)
        out.append(nj)
        x, x_prev = nj, zj
    return out


class FilteredRegressor:
    """The low-pass F_m(s) = (λ/(s + λ))^m (λ in 1/s, order m = 1 or 2, a
    cascade of m first-order stages) on the regressors and the applied
    force, sampled every ``dt`` (s); each stage discretized by the Tustin rule.

    Call :meth:`update` once per sample with Y_p = ``Y_momentum(q, q̇_a)``,
    Y_b = ``Y_momentum_bias(q, q̇_a)`` (n × γ each) and the applied force τ
    (n,) [N | N m]; it returns (W, τ_f) with W θ ≈ τ_f, where
    W = λ(F_{m−1}[Y_p] − F_m[Y_p]) + F_m[Y_b] (F_0 = identity) and τ_f = F_m[τ].
    The stages on Y_p start at Y_p(0), those on Y_b and τ at 0.
    """

    def __init__(self, lam: float, dt: float, order: int = 2):
        if not (np.isfinite(lam) and lam > 0):
            raise InputValueError(f"filter bandwidth lam must be > 0 (1/s), got {lam!r}")
        if not (np.isfinite(dt) and dt > 0):
            raise InputValueError(f"sample time dt must be > 0 (s), got {dt!r}")
        if order not in FILTER_ORDERS:
            raise InputValueError(f"filter order must be one of {list(FILTER_ORDERS)}, got {order!r}")
        self.lam, self.dt, self.order = float(lam), float(dt), int(order)
        h = 0.5 * self.lam * self.dt
        self._a, self._b = (1 - h) / (1 + h), h / (1 + h)
        self.reset()

    def reset(self) -> None:
        """Forget the filter states; the next :meth:`update` starts them."""
        #: per stage j = 1..m: F_j[Y_p], F_j[Y_b], F_j[τ] (None before the first update)
        self._zp = self._zb = self._zt = None
        #: the inputs (Y_p, Y_b, τ) of the last update
        self._prev = None

    def update(self, Y_p, Y_b, tau):
        """Advance one sample; returns (W, τ_f) (copies)."""
        Y_p, Y_b = np.asarray(Y_p, float), np.asarray(Y_b, float)
        tau = np.asarray(tau, float).ravel()
        if Y_p.ndim != 2 or Y_p.shape != Y_b.shape or tau.shape != (Y_p.shape[0],):
            raise InputValueError(f"Y_p {Y_p.shape}, Y_b {Y_b.shape} and tau {tau.shape} do not "
                                  "match (n × γ, n × γ, n)")
        if not (np.all(np.isfinite(Y_p)) and np.all(np.isfinite(Y_b)) and np.all(np.isfinite(tau))):
            raise InputValueError("Y_p, Y_b or tau holds NaN or inf")
        m = self.order
        if self._zp is None:
            self._zp = [Y_p.copy() for _ in range(m)]
            self._zb = [np.zeros_like(Y_b) for _ in range(m)]
            self._zt = [np.zeros_like(tau) for _ in range(m)]
        else:
            if self._zp[0].shape != Y_p.shape:
                raise InputValueError(f"regressor shape changed from {self._zp[0].shape} to {Y_p.shape}")
            pp, pb, pt = self._prev
            self._zp = tustin_cascade(self._zp, Y_p, pp, self._a, self._b)
            self._zb = tustin_cascade(self._zb, Y_b, pb, self._a, self._b)
            self._zt = tustin_cascade(self._zt, tau, pt, self._a, self._b)
        self._prev = (Y_p.copy(), Y_b.copy(), tau.copy())
        lower = Y_p if m == 1 else self._zp[m - 2]          # F_{m−1}[Y_p]
        W = self.lam * (lower - self._zp[m - 1]) + self._zb[m - 1]
        return W, self._zt[m - 1].copy()
