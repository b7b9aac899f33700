"""The combined controller K̄* of the convex combination (6.8)-(6.10),
realized by a Youla (Q) parametrization of the augmented plant (6.62).

(6.9) cannot be evaluated as printed (P_zu is 2n × n, P_yw is 2n × 3n; neither
is invertible), docs/departures.md §6. Instead:

1. Pick a stabilizing nominal controller K₀ (here a sample, u = K₀ y static)
   and close it around the plant: u = K₀ y + u'. The resulting plant P₀
   (inputs (w, u'), outputs (z, y)) is stable; G₀ = P₀_yu'.
2. For a stable G₀ every stabilizing controller of the u' loop is
   K' = Q (I + G₀ Q)⁻¹ with Q stable, Q = K'(I − G₀K')⁻¹, and every closed-loop
   map is affine in Q:  H̄(Q) = P₀_zw + P₀_zu' Q P₀_yw. Sample i has
   K'_i = K_i − K₀ (static), so
       Q_i = (A + B_u K_i C_y,  B_u K'_i,  K'_i C_y,  K'_i),
   whose A is the closed-loop matrix of sample i (stable).
3. Q* = Σλᵢ Qᵢ (Σλᵢ = 1) gives H̄(Q*) = Σλᵢ H̄(Qᵢ) = Σλᵢ H̄ᵢ (6.10) for every
   block of the augmented loop, T* (6.67) included, and
   K̄* = K₀ + Q*(I + G₀Q*)⁻¹ stabilizes (Q* is stable).
4. K̄* is reduced to a minimal realization (orthogonal staircase,
   :meth:`StateSpace.minreal`).

Every step is transfer-function algebra, so it holds unchanged in discrete
time (z for s): with the 1 kHz plant of :mod:`.sampled` (``plant=``) the
samples are the static gains as discrete systems, G₀, Qᵢ, Q* and K̄* are
discrete, and K̄* is the controller that runs (:mod:`.controller`), with no
discretization of a continuous design. The continuous design (default
plant (6.62)) is a diagnostic; :meth:`Combination.discrete` gives its
bilinear (Tustin) discretization, s = (2/Δt)(z − 1)/(z + 1), to run it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

from .samples import SampleController, augmented_plant, closed_loop
from .statespace import DiscreteStateSpace, StateSpace, parallel

#: Relative tolerance of the rank decisions of the minimal realization.
MINREAL_TOL = 1e-10


@dataclass(frozen=True)
class Combination:
    """The combined design: λ, the samples, Q*, K̄* (continuous, minimal) and
    the closed loop formed from the plant and K̄*."""
    lam: np.ndarray
    samples: tuple
    nominal: int
    Q: StateSpace
    K: StateSpace
    closed_loop: StateSpace

    def discrete(self, dt: float = 1e-3):
        """The controller to run at sample time ``dt`` (s): K̄* itself if it
        was designed on the discrete loop (``dt`` must match), else its
        Tustin discretization (the continuous diagnostic)."""
        if isinstance(self.K, DiscreteStateSpace):
            if abs(self.K.dt - dt) > 1e-12 * dt:
                raise InputValueError(f"the design's sample time is {self.K.dt} s, not {dt} s")
            return self.K
        return self.K.discretize(dt, "tustin")


def _check_lambda(lam, m):
    lam = np.asarray(lam, float)
    if lam.shape != (m,) or not np.all(np.isfinite(lam)):
        raise InputValueError(f"lambda must be {m} finite numbers, got {lam!r}")
    if np.any(lam < -1e-12) or abs(lam.sum() - 1.0) > 1e-9:
        raise InputValueError(f"lambda must be a convex combination (>= 0, sum 1), got {lam} "
                              f"(sum {lam.sum():.12g})")
    return np.clip(lam, 0.0, None) / np.clip(lam, 0.0, None).sum()


def _plant_parts(n, plant):
    """(P, B_u, C_y) of the augmented plant (default (6.62)): u the last n
    inputs, y the last 2n outputs (D_yu = 0 for both plants)."""
    P = augmented_plant(n) if plant is None else plant
    return P, P.B[:, -n:], P.C[-2 * n:]


def youla_parameter(sample: SampleController, nominal: SampleController, plant=None) -> StateSpace:
    """Q_i of sample i about the nominal controller K₀ (step 2 above)."""
    n = sample.n
    P, Bu, Cy = _plant_parts(n, plant)
    Ki, K0 = -sample.gain, -nominal.gain
    Kp = Ki - K0
    return P._like(P.A + Bu @ Ki @ Cy, Bu @ Kp, Kp @ Cy, Kp)


def combine(samples, lam, nominal: int | None = None, tol: float = MINREAL_TOL,
            plant=None) -> Combination:
    """K̄* for the combination vector λ (6.10) via Q* = Σλᵢ Qᵢ, on ``plant``
    (default the continuous (6.62); :func:`.sampled.discrete_plant`: the 1 kHz loop).

    ``nominal`` is the index of the sample used as K₀ (default: the one with
    the largest λ; any stabilizing K₀ gives the same K̄* in exact arithmetic)."""
    samples = tuple(samples)
    if not samples:
        raise InputValueError("no sample controllers")
    n = samples[0].n
    if any(s.n != n for s in samples):
        raise InputValueError("sample controllers of different sizes")
    lam = _check_lambda(lam, len(samples))
    k0 = int(np.argmax(lam)) if nominal is None else int(nominal)
    K0s = samples[k0]
    if not K0s.closed_loop(plant).is_stable():
        raise InputValueError(f"nominal sample {K0s.name!r} does not stabilize the plant")
    Qs = [youla_parameter(s, K0s, plant) for s in samples]
    for s, Q in zip(samples, Qs, strict=True):
        if not Q.is_stable():
            raise InputValueError(f"sample {s.name!r} does not stabilize the plant (Q unstable)")
    keep = [i for i in range(len(samples)) if i != k0 and lam[i] > 0]
    Qstar = parallel([Qs[i] for i in keep], lam[keep]) if keep else Qs[k0]   # Q₀ = 0
    Qstar = Qstar.minreal(tol)
    K = controller_from_q(Qstar, K0s, plant)
    K = K.minreal(tol)
    return Combination(lam, samples, k0, Qstar, K, closed_loop(K, n, plant))


def controller_from_q(Q: StateSpace, nominal: SampleController, plant=None) -> StateSpace:
    """K̄ = K₀ + Q (I + G₀ Q)⁻¹ as one state-space system y → u (states of Q,
    then of G₀ = (A + B_u K₀ C_y, B_u, C_y, 0))."""
    n = nominal.n
    P, Bu, Cy = _plant_parts(n, plant)
    K0 = -nominal.gain
    A0 = P.A + Bu @ K0 @ Cy
    AQ, BQ, CQ, DQ = Q.A, Q.B, Q.C, Q.D
    nq = Q.nx
    # ζ = y − C_y x_G ;  u' = C_Q x_Q + D_Q ζ ;  ẋ_Q = A_Q x_Q + B_Q ζ ;  ẋ_G = A0 x_G + B_u u'
    A = np.block([[AQ, -BQ @ Cy], [Bu @ CQ, A0 - Bu @ DQ @ Cy]])
    B = np.vstack([BQ, Bu @ DQ])
    C = np.hstack([CQ, -DQ @ Cy])
    D = DQ + K0
    if nq == 0:
        A, B, C = A0 - Bu @ DQ @ Cy, Bu @ DQ, -DQ @ Cy
    return P._like(A, B, C, D)
