"""The H∞ norm ‖G‖∞ = sup_ω σ_max(G(jω)) of a stable continuous-time system,
by the level-set (Hamiltonian) algorithm of Boyd, Balakrishnan & Kabamba
(1989) with the quadratically convergent midpoint update of Bruinsma &
Steinbuch (1990), "A fast algorithm to compute the H∞-norm of a transfer
function matrix", Systems & Control Letters 14: 287-293.

For γ > σ_max(D), γ is a singular value of G(jω) at some ω if and only if the
Hamiltonian

    H(γ) = [ A + B R⁻¹ Dᵀ C              B R⁻¹ Bᵀ            ]
           [ −Cᵀ (I + D R⁻¹ Dᵀ) C     −(A + B R⁻¹ Dᵀ C)ᵀ ],   R = γ² I − DᵀD,

has the eigenvalue jω. Each iteration sets γ = (1 + 2 tol)·γ_lb; if H(γ) has
no imaginary eigenvalue, ‖G‖∞ < γ and the norm is bracketed in
[γ_lb, (1 + 2 tol)γ_lb]; otherwise the imaginary eigenvalues ω₁ < … < ω_k
mark the intervals where σ_max(G(jω)) > γ, and γ_lb becomes the largest
σ_max at their midpoints. Every γ_lb is an evaluated singular value, so it is
a true lower bound whatever the eigenvalue tolerance; a grid is used only
for the starting value. This is the specification φ_R = ‖T*‖∞ of (6.85).

Discrete time: ‖G‖∞ = sup_θ σ_max(G(e^{jθ})) of a stable
:class:`~.statespace.DiscreteStateSpace` is the H∞ norm of its bilinear
(Cayley) equivalent G_c(s) = G((1 + s)/(1 − s))
(:meth:`~.statespace.DiscreteStateSpace.bilinear_equivalent`), which maps
the unit circle onto the imaginary axis one to one, so the same certified
algorithm applies without a grid; the peak frequency is mapped back,
θ = 2 arctan ω_c, ω = θ/Δt (rad/s, ≤ the Nyquist frequency π/Δt).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

from .statespace import DiscreteStateSpace, StateSpace

#: An eigenvalue λ of H(γ) counts as imaginary if |Re λ| ≤ this × max(1, |λ|).
#: Generous on purpose: a false "imaginary" eigenvalue only adds a test
#: frequency (γ_lb stays a true lower bound), a missed one could stop early.
IMAG_TOL = 1e-7


@dataclass(frozen=True)
class HinfNorm:
    """value (the lower bound γ_lb, attained at ``frequency`` rad/s; ∞ → inf),
    upper (certified upper bound), iterations."""
    value: float
    upper: float
    frequency: float
    iterations: int

    @property
    def db(self) -> float:
        return 20.0 * np.log10(self.value)


def _sigma_max(G: StateSpace, w: float) -> float:
    if np.isinf(w):
        return float(np.linalg.norm(G.D, 2))
    return float(np.linalg.norm(G(1j * w), 2))


def hinf_norm(G: StateSpace, tol: float = 1e-10, max_iter: int = 100) -> HinfNorm:
    """‖G‖∞ of a stable G to relative accuracy ``tol`` (the true norm lies in
    [value, value·(1 + 2 tol)]). Raises :class:`InputValueError` if G is not
    stable (‖G‖∞ of the L∞ extension would not be the H∞ norm). A
    :class:`DiscreteStateSpace` is handled through its bilinear equivalent
    (module docstring); ``frequency`` is then in rad/s of its sample time."""
    if isinstance(G, DiscreteStateSpace):
        if not G.is_stable():
            raise InputValueError("hinf_norm: the discrete system is not stable (poles on or "
                                  "outside the unit circle): its H∞ norm is infinite")
        h = hinf_norm(G.bilinear_equivalent(), tol, max_iter)
        return HinfNorm(h.value, h.upper, 2.0 * float(np.arctan(h.frequency)) / G.dt, h.iterations)
    if not G.is_stable():
        raise InputValueError("hinf_norm: the system is not stable (poles in the closed right "
                              "half plane): its H∞ norm is infinite")
    A, B, C, D = G.A, G.B, G.C, G.D
    n = G.nx
    if n == 0:
        v = float(np.linalg.norm(D, 2))
        return HinfNorm(v, v, np.inf, 0)
    # starting lower bound: ω = 0, ∞, the pole magnitudes and a coarse grid
    p = G.poles()
    cands = [0.0, np.inf] + list(np.abs(p)) + list(np.abs(p.imag))
    mags = np.abs(p[np.abs(p) > 0])
    lo = np.log10(mags.min()) - 2 if mags.size else -2
    hi = np.log10(mags.max()) + 2 if mags.size else 2
    cands += list(np.logspace(lo, hi, 60))
    vals = [_sigma_max(G, w) for w in cands]
    k = int(np.argmax(vals))
    g_lb, w_peak = vals[k], cands[k]
    if g_lb == 0.0:
        return HinfNorm(0.0, 0.0, 0.0, 0)
    m = B.shape[1]
    for it in range(1, max_iter + 1):
        gamma = (1.0 + 2.0 * tol) * g_lb
        R = gamma ** 2 * np.eye(m) - D.T @ D
        Ri = np.linalg.inv(R)
        Af = A + B @ Ri @ D.T @ C
        Ham = np.block([[Af, B @ Ri @ B.T],
                        [-C.T @ (np.eye(C.shape[0]) + D @ Ri @ D.T) @ C, -Af.T]])
        ev = np.linalg.eigvals(Ham)
        imag = ev[np.abs(ev.real) <= IMAG_TOL * np.maximum(1.0, np.abs(ev))]
        w = np.unique(np.round(np.sort(np.abs(imag.imag)), 14))
        if w.size == 0:
            return HinfNorm(g_lb, gamma, float(w_peak), it)
        pts = list(w) if w.size == 1 else list(0.5 * (w[:-1] + w[1:])) + list(w)
        vals = [_sigma_max(G, x) for x in pts]
        k = int(np.argmax(vals))
        if vals[k] <= g_lb:
            # no progress: the imaginary eigenvalues are tangential (a double
            # root at the peak) within tolerance; the bracket is [g_lb, gamma]
            return HinfNorm(g_lb, gamma, float(w_peak), it)
        g_lb, w_peak = vals[k], pts[k]
    raise InputValueError(f"hinf_norm did not converge in {max_iter} iterations")
