"""The augmented plant of the loop that runs: the feedback-linearized plant
(6.61)-(6.62) under the 1 kHz controller of :mod:`.controller`, exactly at
the samples (zero-order hold), in error coordinates.

Per sample k the controller reads e_k = y_k − q^d_k, forms the error rate
with :class:`prr_dyn.control.base.VelocityEstimator` (backward difference
through a first-order low-pass, α = exp(−2π f_c Δt), started at rest on the
first reading),

    ê_k = α ê_{k−1} + (1 − α)(e_k − e_{k−1})/Δt,

and holds τ_k = Ĥ(q̈^d_k + v_k) + Ĉq̇ + Ĝ (6.21) over [t_k, t_{k+1}), with the
held-interval mean acceleration ā_k = (q̇^d_{k+1} − q̇^d_k)/Δt as q̈^d_k.
To first order (6.49) the plant is q̈ = ā_k + v_k + ς_k on the interval, so

    e_{k+1} = e_k + Δt ė_k + Δt²/2 (v_k + ς_k) − r_k,
    ė_{k+1} = ė_k + Δt (v_k + ς_k),

r_k = q^d_{k+1} − q^d_k − (q̇^d_k + q̇^d_{k+1})Δt/2 the part of the reference
the held acceleration does not reproduce (zero for piecewise-constant q̈^d
switching on samples). This is a discrete LTI plant (:func:`discrete_plant`):

* states x = (e_k, ė_k, e_{k−1} + n_{k−1}, ê_{k−1}) (4n),
* inputs w = (r_k, ς_k, n_k) (3n), then u = v_k (n),
* outputs z = (e_k, ė_k, δ_k = v_k) (3n), then the measurement
  y = (e_k + n_k, ê_k) (the estimator differences the reading),

n_k the encoder's reading error (quantization and noise, :mod:`.noise`):
the controller sees e_k + n_k, the specifications judge e_k.

It contains everything the continuous loop of :mod:`.samples` leaves out:
the zero-order hold, the held (one-interval) feed-forward and the
estimator's lag; closing it with a discrete controller u = K y gives the
1 kHz closed loop whose blocks the discrete design (:mod:`.design`) combines.
T* (6.67) is the block ς_k → δ_k (ς held over the interval, as the plant
sees it). Units SI (m, m/s, m/s²).
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError

from .statespace import DiscreteStateSpace


def discrete_plant(n: int, dt: float, alpha: float) -> DiscreteStateSpace:
    """The plant of the module docstring: inputs (r, ς, n, v), outputs (e, ė, δ, e + n, ê)."""
    if int(n) != n or n < 1:
        raise InputValueError(f"n must be a positive integer, got {n!r}")
    if not (np.isfinite(dt) and dt > 0):
        raise InputValueError(f"sample time must be > 0 s, got {dt!r}")
    if not (0 <= alpha < 1):
        raise InputValueError(f"estimator alpha must be in [0, 1), got {alpha!r}")
    n = int(n)
    I, Z = np.eye(n), np.zeros((n, n))
    g = (1.0 - alpha) / dt
    A = np.block([[I, dt * I, Z, Z], [Z, I, Z, Z], [I, Z, Z, Z], [g * I, Z, -g * I, alpha * I]])
    Ba = np.vstack([0.5 * dt * dt * I, dt * I, Z, Z])            # acceleration v + ς
    Br = np.vstack([-I, Z, Z, Z])
    Bn = np.vstack([Z, Z, I, g * I])                              # the reading error
    B = np.hstack([Br, Ba, Bn, Ba])
    Ce = np.hstack([I, Z, Z, Z])
    Cde = np.hstack([Z, I, Z, Z])
    Cest = np.hstack([g * I, Z, -g * I, alpha * I])               # ê_k from the state
    C = np.vstack([Ce, Cde, np.zeros((n, 4 * n)), Ce, Cest])
    D = np.zeros((5 * n, 4 * n))
    D[2 * n:3 * n, 3 * n:] = I                                    # δ = v
    D[3 * n:4 * n, 2 * n:3 * n] = I                               # y = e + n
    D[4 * n:, 2 * n:3 * n] = g * I                                # ê sees n_k
    return DiscreteStateSpace(A, B, C, D, dt)


def reference_residual(q, dq, dt: float) -> np.ndarray:
    """r_k (N, n) of the module docstring, 0 at the last sample (m)."""
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    r = np.zeros_like(q)
    r[:-1] = np.diff(q, axis=0) - 0.5 * dt * (dq[:-1] + dq[1:])
    return r
