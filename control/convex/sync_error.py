"""The model-free synchronization error of ch. 6, (6.11)-(6.19).

Synchronization goal (6.11): q_1/ρ_1 = … = q_n/ρ_n, where ρ_i is the travel
of joint i over the whole desired trajectory. Its linearization (6.12)-(6.14)
gives the synchronization error (6.15)-(6.16)

    ε̄ = S e,   S_ii = 2 s_i,  S_i,i±1 = −s_i±1 (indices cyclic),  s_i = 1/ρ_i,

and the coupling error (6.19)  ē* = (I + σS) e.

Read with care (docs/departures.md §6):

* ρ comes from the inverse kinematics ((4.4) on the P-R-R) of the design step's end points,
  ρ = q(x_end) − q(x_start) (m), never the printed (23.025, 9.159, −30.583) mm.
* S has units 1/m, so σ is a length (m): the thesis's "σ = diag{0.2}" is
  0.2 mm = 2·10⁻⁴ m (:data:`SIGMA_THESIS`), and σS is dimensionless.
* S is singular, S ρ = 0 (a motion along the path is perfectly synchronized),
  not "of full rank" as printed; I + σS is invertible for small σ, which
  :func:`coupling_matrix` checks.
* (6.18) prints ē* = e + σSε̄, which is (I + σS²)e; (6.19), (I + σS)e, is used.

Errors are e = q − q^d (m for the P-R-R's prismatic joints).
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError, SingularConfiguration
from prr_dyn.model.state import as_vector

#: σ of the thesis, "diag{0.2}" read as 0.2 mm (m).
SIGMA_THESIS = 2e-4

#: A joint whose travel |ρ_i| is below this (m) does not move: s_i = 1/ρ_i
#: (6.17) is undefined and (6.11) cannot be formed.
MIN_TRAVEL = 1e-6

#: I + σS with a condition number above this is refused: (6.19) is the
#: position error corrected by the synchronization error, so it must stay a
#: well-conditioned weighting of e. Above 100 the synchronization term
#: outweighs e by two orders of magnitude (σ = 0.2 m on the ch6-step travels
#: gives 698; the intended σ = 0.2 mm gives 1.080).
MAX_COUPLING_CONDITION = 100.0


def joint_travel(ik, start_pose, end_pose) -> np.ndarray:
    """ρ = q(end) − q(start) (m | rad) (6.11) by the inverse kinematics
    ``ik`` (pose → actuated q; on the P-R-R its (4.4)) of the end points of
    the desired trajectory (task coordinates, m and rad)."""
    return np.asarray(ik(end_pose), float) - np.asarray(ik(start_pose), float)


def synchronization_matrix(rho) -> np.ndarray:
    """S (6.17) (1/m) from the joint travels ρ (m), any n ≥ 2.

    Row i of ε̄ = S e is (6.15): 2e_i/ρ_i − e_{i+1}/ρ_{i+1} − e_{i−1}/ρ_{i−1}
    (cyclic; for n = 2 both neighbours are the other joint). S ρ = 0."""
    rho = np.asarray(rho, dtype=float)
    if rho.ndim != 1 or rho.size < 2:
        raise InputValueError(f"rho must be a vector of at least 2 joint travels, got {rho!r}")
    rho = as_vector(rho, rho.size, "rho")
    if np.any(np.abs(rho) < MIN_TRAVEL):
        i = int(np.argmin(np.abs(rho)))
        raise InputValueError(f"joint {i + 1} travels {rho[i]:.3g} m < {MIN_TRAVEL:g} m: the "
                              "synchronization goal (6.11) q_i/rho_i is undefined for it")
    n = rho.size
    s = 1.0 / rho
    S = np.zeros((n, n))
    for i in range(n):
        S[i, i] += 2.0 * s[i]
        S[i, (i + 1) % n] -= s[(i + 1) % n]
        S[i, (i - 1) % n] -= s[(i - 1) % n]
    return S


def coupling_matrix(S, sigma) -> np.ndarray:
    """I + σS (6.19), σ (m) a scalar or the diagonal of the diagonal σ.
    Raises :class:`SingularConfiguration` if it is (nearly) singular."""
    S = np.asarray(S, float)
    if S.ndim != 2 or S.shape[0] != S.shape[1] or not np.all(np.isfinite(S)):
        raise InputValueError("S must be a finite square matrix")
    n = S.shape[0]
    sig = np.broadcast_to(np.asarray(sigma, float), (n,)).copy() if np.ndim(sigma) <= 1 else None
    if sig is None or not np.all(np.isfinite(sig)) or np.any(sig < 0):
        raise InputValueError(f"sigma must be a length (m) >= 0, scalar or {n} values, got {sigma!r}")
    M = np.eye(n) + sig[:, None] * S
    c = np.linalg.cond(M)
    if not c < MAX_COUPLING_CONDITION:
        raise SingularConfiguration(f"I + sigma S is ill-conditioned (condition {c:.3g}): sigma "
                                    f"{sig} m is too large for the joint travels (sigma is a "
                                    "length; the thesis's 0.2 is 0.2 mm)")
    return M


def synchronization_error(S, e) -> np.ndarray:
    """ε̄ = S e (6.16) (dimensionless)."""
    S = np.asarray(S, float)
    return S @ as_vector(e, S.shape[0], "e")


def coupling_error(S, sigma, e) -> np.ndarray:
    """ē* = (I + σS) e (6.19) (m)."""
    return coupling_matrix(S, sigma) @ as_vector(e, np.asarray(S).shape[0], "e")
