"""The encoder in the discrete C-S design: its reading error as a second
exogenous input of the 1 kHz loop, and the specifications with its share.

The reading y_k = δ·round((q_k + ν_k)/δ) (:mod:`prr_dyn.simulation.simulator`,
ν_k Gaussian of standard deviation σ, δ the count) is q_k + n_k, the reading
error n_k entering the loop at the measurement (:func:`.sampled.discrete_plant`,
input n). With σ = δ/2 (the default encoders) the quantization error is
uniform on ±δ/2 and white to within exp(−2π²σ²/δ²) = 0.7 % (Widrow's
condition: the characteristic function of ν at 2π/δ), so n_k is white with
variance s² = σ² + δ²/12 (:attr:`EncoderNoise.std`, 0.87 µm for the default
encoders).

Its share of a specification. The task error of a closed loop at sample k
is Δx_k = a_k + J_k Σ_{i≤k} H(i) n_{k−i}, a_k the error of the test signal
(:mod:`.specs`), H the loop's n → e impulse response. The noise's part has
covariance s² Γ_k, Γ_k = J_k (Σ_{i≤k} H(i)H(i)ᵀ) J_kᵀ, and its standard
deviation in the worst direction of the plane is s ‖Γ_k‖^{1/2}. The
specification with the encoder is the test signal's response plus κ such
deviations:

    φ_k = ‖a_k‖ + κ s √λ_max(Γ_k) ≤ b_k

(κ = :data:`KAPPA`, a stated multiple of the deviation; κ = 0 gives ‖a_k‖,
the noise-free specification). For a combination Σλⱼ H̄ⱼ (the Youla
combination closes every block, the noise's included, to Σλⱼ H̄ⱼ), a_k
is Σλⱼ a_k^j and Γ_k = Σⱼₗ λⱼλₗ Γ_k^{jl}, Γ_k^{jl} = J_k(Σ_i H_j(i)H_l(i)ᵀ)J_kᵀ
(:func:`cross_gram`): √λ_max(Γ_k) = ‖Σλⱼ G_j‖₂ is a norm of a linear
function of λ (G_j = J_k[H_j(k) … H_j(0)]), so φ_k is convex in the closed
loop and the multi-model LP (:mod:`.multimodel`) imposes it by the same
supporting hyperplanes (:func:`cut`).

Why a multiple of the deviation, not the worst case. With |n_k| ≤ δ/2 + 3σ
the worst case of the noise's part is that bound times the ℓ1 norm of J_k H;
a worst-case bound on an unbounded Gaussian does not exist, and one on the
quantization alone is reached only by a reading error that stays at +δ/2 in
phase with the loop's impulse response, which a dithered encoder does not
produce. What these bounds are for the ``ch6-step`` design, and why it keeps
κ = 0: docs/departures.md §6, "The encoder in the design".
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

#: The default multiple κ of an :class:`EncoderNoise` (one deviation; the
#: design's own default is :data:`.design.DEFAULT_KAPPA`).
KAPPA = 1.0


@dataclass(frozen=True)
class EncoderNoise:
    """The encoder the design assumes: count ``resolution`` δ (m), noise
    ``noise_std`` σ (m), multiple ``kappa`` of the reading error's standard
    deviation (module docstring)."""
    resolution: float
    noise_std: float
    kappa: float = KAPPA

    def __post_init__(self):
        for k in ("resolution", "noise_std", "kappa"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise InputValueError(f"encoder noise: {k} must be finite and >= 0, got {v!r}")

    @classmethod
    def of(cls, sensors, kappa: float = KAPPA) -> EncoderNoise:
        """From a :class:`prr_dyn.simulation.config.SensorConfig`."""
        return cls(float(sensors.resolution), float(sensors.noise_std), float(kappa))

    @property
    def std(self) -> float:
        """s = √(σ² + δ²/12) (m): the reading error's standard deviation."""
        return float(np.sqrt(self.noise_std ** 2 + self.resolution ** 2 / 12.0))

    @property
    def scale(self) -> float:
        """κ s (m)."""
        return self.kappa * self.std


def impulse_responses(loops, t, n: int) -> np.ndarray:
    """H (m, N, n, n): the n → e impulse response (:func:`.samples.noise_map`)
    of each discrete closed loop at the samples ``t``."""
    from .samples import noise_map
    N = t.size
    H = np.zeros((len(loops), N, n, n))
    for j, cl in enumerate(loops):
        sub = noise_map(cl, n)
        for i in range(n):
            u = np.zeros((N, n))
            u[0, i] = 1.0
            H[j, :, :, i] = sub.simulate(t, u)
    return H


def cross_gram(H, J, scale: float) -> np.ndarray:
    """(κs)² Γ^{jl}_k (m, m, N, 2, 2) of the module docstring: H (m, N, n, n)
    the loops' impulse responses, J (N, 2, n) the task map along the reference."""
    S = np.cumsum(np.einsum("jkab,lkcb->jlkac", H, H), axis=2)          # Σ_{i≤k} H_j(i) H_l(i)ᵀ
    return scale ** 2 * np.einsum("kpa,jlkac,kqc->jlkpq", J, S, J)


def gram_at(G, lam) -> np.ndarray:
    """(κs)² Γ_k (N, 2, 2) of the combination λ."""
    return np.einsum("jlkpq,j,l->kpq", G, lam, lam)


def worst(V, M) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(φ (C, N), u (C, N, 2), w (N, 2) or None): φ = ‖V‖ + √λ_max(M), u the
    unit direction of V, w M's top unit eigenvector. V (C, N, 2) the
    responses, M (N, 2, 2) the encoder's (κs)²Γ_k (None: no encoder, φ = ‖V‖)."""
    nv = np.linalg.norm(V, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(nv[..., None] > 0, V / nv[..., None], np.eye(V.shape[-1])[0])
    if M is None:
        return nv, u, None
    ev, vec = np.linalg.eigh(M)                               # ascending
    return nv + np.sqrt(np.clip(ev[:, -1], 0, None))[None], u, vec[:, :, -1]


def cut(errors_ck, G_k, lam, u, w=None) -> np.ndarray:
    """The supporting hyperplane of φ_k at λ (m,): row_j = u·a_k^j +
    wᵀ(Σₗ λₗ G^{lj}_k)w / √(wᵀ G_k(λ) w), u the direction of a_k(λ), w the
    top eigenvector of G_k(λ) (the second term 0 without the encoder), so
    row·λ = φ_k(λ) and row·λ' ≤ φ_k(λ') for every λ' (Cauchy-Schwarz on
    both terms). errors_ck (m, 2): the samples' a_k; G_k (m, m, 2, 2) or None."""
    row = errors_ck @ u
    if G_k is not None and w is not None:
        Gl = np.einsum("ljpq,l->jpq", G_k, lam)
        q = float(w @ np.einsum("j,jpq->pq", lam, Gl) @ w)
        if q > 0:
            row = row + np.einsum("p,jpq,q->j", w, Gl, w) / np.sqrt(q)
    return row
