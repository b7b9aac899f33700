"""Least-squares identification of a parameter set: stacked regressors over
random states, base parameters (the identifiable combinations of π) and
the least-squares θ̂ with the condition number of the stacked Y_θ
(:mod:`prr_dyn.identification.parameters` for the sets θ ↦ π)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from prr_dyn.errors import InputValueError

if TYPE_CHECKING:
    from .parameters import ParameterSet

__all__ = ["BaseParameters", "Identification", "base_parameters", "identify",
           "stacked_regressor", "stacked_velocities"]


def stacked_regressor(mech, n_states: int = 50, seed: int = 0, regressor=None,
                      acceleration_scale: float = 5.0, friction=None):
    """(W, τ): π-regressors and torques at ``n_states`` random consistent
    states (q̈_a ~ N(0, ``acceleration_scale``)), stacked row-wise:
    W (n_states n, n_pi), τ (n_states n,). ``friction`` (a
    :class:`~prr_dyn.model.friction.DriveFriction`, N | N m) adds the drive
    friction f(q̇_a) of that state to τ: the torques of a plant with friction;
    the states' velocities are :func:`stacked_velocities` (same seed).

    ``regressor(state, qdd_a) -> Y`` defaults to the Pinocchio path
    Tᵀ computeJointTorqueRegressor(q, T q̇_a, T q̈_a + Ṫ q̇_a).
    """
    from prr_dyn.model.properties import sample_states
    from prr_dyn.model.state import inverse_dynamics
    if n_states < 1:
        raise InputValueError(f"n_states must be >= 1, got {n_states}")
    if regressor is None:
        data = mech.model.createData()

        def regressor(s, qdd):
            a = s.T @ qdd + s.Tdot @ s.v_a
            return s.T.T @ pin.computeJointTorqueRegressor(mech.model, data, s.q, s.v, a)
    states, _ = sample_states(mech, n_states, seed)
    rng = np.random.default_rng(seed + 1)
    W, tau = [], []
    for s in states:
        qdd = rng.normal(size=mech.n) * acceleration_scale
        W.append(np.asarray(regressor(s, qdd), float))
        tau.append(inverse_dynamics(s, qdd) + (0.0 if friction is None else friction.force(s.v_a)))
    return np.vstack(W), np.concatenate(tau)


def stacked_velocities(mech, n_states: int = 50, seed: int = 0) -> np.ndarray:
    """The actuated velocities q̇_a (n_states, n) (m/s | rad/s) of the states
    of :func:`stacked_regressor` with the same ``seed``: the ``v`` of
    :func:`identify` for a parameter set with friction."""
    from prr_dyn.model.properties import sample_states
    states, _ = sample_states(mech, n_states, seed)
    return np.array([s.v_a for s in states])


@dataclass(frozen=True)
class BaseParameters:
    """Identifiable combinations π_b = B π (r of them) with W π = W[:, independent] π_b.

    independent : indices of the r π columns kept (column-pivoted QR order)
    B : (r, n_pi) map from π; names : description of each combination
    rank : r; singular_ratio : |R_rr| / |R_00| of the last kept pivot
    """
    independent: np.ndarray
    B: np.ndarray
    names: tuple
    rank: int
    singular_ratio: float

    def of(self, pi) -> np.ndarray:
        return self.B @ np.asarray(pi, float)

    def regressor(self, Y) -> np.ndarray:
        """Y_b = Y[:, independent], so that Y π = Y_b π_b."""
        return np.asarray(Y, float)[..., self.independent]


def base_parameters(W, names=None, tol: float = 1e-9) -> BaseParameters:
    """Base parameters from a stacked regressor W (rows × n_pi), e.g.
    :func:`stacked_regressor`. Column-pivoted QR W P = Q R; the rank r counts
    pivots |R_kk| > ``tol``·|R_00| (columns scaled to unit norm first, so
    that kg and kg m² columns compare). With R = [R11 R12] (r rows),
    β = R11⁻¹ R12 and π_b = π_indep + β π_dep."""
    W = np.asarray(W, float)
    if W.ndim != 2 or not np.all(np.isfinite(W)):
        raise InputValueError("W must be a finite 2-D array (rows × n_pi)")
    n_pi = W.shape[1]
    names = tuple(names) if names is not None else tuple(f"pi[{k}]" for k in range(n_pi))
    scale = np.linalg.norm(W, axis=0)
    scale[scale == 0] = 1.0
    Ws = W / scale
    import scipy.linalg  # lazily: over 0.5 s to import, needed only here
    _, R, P = scipy.linalg.qr(Ws, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    r = int(np.sum(d > tol * d[0])) if d.size and d[0] > 0 else 0
    if r == 0:
        raise InputValueError("the regressor is zero: no parameter is identifiable")
    ind, dep = P[:r], P[r:]
    beta_s = scipy.linalg.solve_triangular(R[:r, :r], R[:r, r:])   # in scaled columns
    beta = beta_s * scale[dep][None, :] / scale[ind][:, None]
    B = np.zeros((r, n_pi))
    B[np.arange(r), ind] = 1.0
    B[:, dep] = beta
    labels = []
    for k in range(r):
        terms = [names[ind[k]]] + [f"{beta[k, j]:+.6g}*{names[dep[j]]}" for j in range(len(dep))
                                   if abs(beta[k, j]) > 1e-12]
        labels.append(" ".join(terms))
    return BaseParameters(np.asarray(ind), B, tuple(labels), r, float(d[r - 1] / d[0]))


@dataclass(frozen=True)
class Identification:
    """θ̂, the condition number of the stacked Y_θ (2-norm, and after scaling
    its columns to unit norm), the RMS torque residual (N | N m) and the rank."""
    theta: np.ndarray
    condition_number: float
    scaled_condition_number: float
    residual_rms: float
    rank: int


def identify(pset: ParameterSet, W, tau, rcond: float = 1e-10, v=None) -> Identification:
    """Least-squares θ̂ from stacked π-regressors W (rows × n_pi) and torques τ:
    min ‖Y_θ θ − (τ − W π_fixed)‖₂ with Y_θ = W E + Φ(v) F
    (:meth:`ParameterSet.regressor`; ``v`` (N, n), the actuated velocities
    of the N stacked states, needed iff the set has friction columns).
    Raises :class:`InputValueError` if Y_θ is rank deficient (θ not
    identifiable from these samples)."""
    W, tau = np.asarray(W, float), np.asarray(tau, float).ravel()
    if W.ndim != 2 or W.shape[0] != tau.size:
        raise InputValueError(f"W has shape {W.shape} but tau has {tau.size} entries")
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(tau))):
        raise InputValueError("W or tau holds NaN or inf")
    A = pset.regressor(W, v)
    b = tau - pset.fixed_torque(W)
    s = np.linalg.svd(A, compute_uv=False)
    rank = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
    if rank < pset.size:
        raise InputValueError(f"parameters {list(pset.names)} are not identifiable from these "
                              f"samples: rank {rank} < {pset.size} (condition number "
                              f"{s[0] / max(s[-1], 1e-300):.3g})")
    theta, *_ = np.linalg.lstsq(A, b, rcond=None)
    cs = np.linalg.norm(A, axis=0)
    scaled = np.linalg.cond(A / np.where(cs > 0, cs, 1.0))
    res = A @ theta - b
    return Identification(theta, float(s[0] / s[-1]), float(scaled),
                          float(np.sqrt(np.mean(res ** 2))), rank)
