"""The constants and the reported state of the bounded-gain-forgetting
composite estimator of A-S and adaptive control (5.8)-(5.10), and its
default parameter scale. The law, its units and its discretization are in
the docstring of :mod:`prr_dyn.control.adaptive` (steps 2-3 and the item
on the parameter scale S there); the update itself is defined once, in the
sample law: :func:`prr_dyn.control.laws.adaptive.bgf_function`.
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["BGFEstimator", "parameter_scale", "speed_scale"]


class BGFEstimator:
    """The validated constants of the discrete bounded-gain-forgetting
    composite estimator (:mod:`prr_dyn.control.adaptive`, steps 2-3):
    ``theta0`` (γ,), ``p0`` = c, ``k0``, ``lambda0`` (1/s), ``dt`` (s), the
    box ``bounds`` and the ``projection``. ``theta``, ``Q`` = P̄⁻¹, ``P`` =
    P̄, ``lam``, ``p_bound``: the estimator's state at the end of the last
    run (written by the law's ``load``), its initial values after
    :meth:`reset`."""

    def __init__(self, theta0, *, p0: float, k0: float, lambda0: float, dt: float, bounds=None,
                 projection=None, scale=None):
        theta0 = np.asarray(theta0, float).ravel()
        #: parameter scale s (γ,), set units: the estimator runs on θ/s
        #: (:mod:`prr_dyn.control.adaptive`, the item on S); Q = P̄⁻¹ is that of θ/s
        self.scale = np.ones(theta0.size) if scale is None else \
            np.broadcast_to(np.asarray(scale, float), theta0.shape).copy()
        if not (np.all(np.isfinite(self.scale)) and np.all(self.scale > 0)):
            raise InputValueError(f"estimator scale must be > 0 and finite, got {scale!r}")
        #: optional projection ``projection(θ_candidate, θ_previous) -> θ``
        #: applied after each update (after the box ``bounds``), e.g. onto the
        #: physically consistent set
        #: (:class:`prr_dyn.identification.consistency.ConsistencyProjection`).
        self.projection = projection
        #: optional projection box (lower, upper) of θ̂ (same units as θ): the
        #: update is clipped onto it. Not in the thesis. With masses ≥ 0 the
        #: controller's Ĥ stays ≥ the known armature > 0 whatever the
        #: estimates do; without excitation, encoder noise makes θ̂ drift
        #: (to negative masses unprojected, to the bound projected).
        self.bounds = None if bounds is None else tuple(
            np.broadcast_to(np.asarray(b, float), theta0.shape).copy() for b in bounds)
        if self.bounds is not None and not np.all(self.bounds[0] <= self.bounds[1]):
            raise InputValueError(f"estimator bounds need lower <= upper, got {bounds!r}")
        for name, v in (("p0", p0), ("k0", k0), ("dt", dt)):
            if not (np.isfinite(v) and v > 0):
                raise InputValueError(f"estimator {name} must be > 0, got {v!r}")
        if not (np.isfinite(lambda0) and lambda0 >= 0) or lambda0 * dt >= 1:
            raise InputValueError(f"lambda0 must be a rate in [0, 1/dt) 1/s, got {lambda0!r}")
        if not p0 < k0:
            raise InputValueError(f"P(0) = p0 I needs p0 < k0 (got {p0} >= {k0})")
        if not np.all(np.isfinite(theta0)):
            raise InputValueError("theta0 holds NaN or inf")
        self.theta0, self.p0, self.k0, self.lambda0, self.dt = theta0, float(p0), float(k0), \
            float(lambda0), float(dt)
        self.reset()

    def reset(self) -> None:
        g = self.theta0.size
        self.theta = self.theta0.copy()
        self.P = np.eye(g) * self.p0
        self.Q = np.eye(g) / self.p0
        self.p_bound = self.p0
        self.lam = self.lambda0 * max(0.0, 1.0 - self.p_bound / self.k0)
        self.active = 0

    @property
    def p_norm(self) -> float:
        """‖P̄‖₂ = 1/λ_min(Q) (exact, for reports; the law uses :attr:`p_bound`)."""
        return 1.0 / float(np.linalg.eigvalsh(self.Q)[0])

    @property
    def p_min(self) -> float:
        """λ_min(P̄) = 1/λ_max(Q)."""
        return 1.0 / float(np.linalg.eigvalsh(self.Q)[-1])


def parameter_scale(pset, theta0, lam_f: float, speed) -> np.ndarray:
    """The default parameter scale s (γ,) of the estimator
    (:mod:`prr_dyn.control.adaptive`, the item on S): |θ̂_i(0)| where it is not 0 (a relative prior); else
    1 set unit for an inertial parameter (kg, kg m, kg m²), λ_f (N s/m per
    kg | N m s/rad per kg m²) for a viscous coefficient and λ_f v_c for a
    Coulomb or static one, v_c (m/s | rad/s) the largest reference speed
    ``speed`` (n,) of the joints the parameter acts on."""
    s = np.ones(pset.size)
    if pset.has_friction:
        F = pset.friction.F
        speed = np.asarray(speed, float)
        for i in pset.friction.columns:
            rows = np.flatnonzero(F[:, i])
            s[i] = lam_f if np.all(rows % 3 == 0) else lam_f * float(np.max(speed[rows // 3]))
    theta0 = np.abs(np.asarray(theta0, float))
    return np.where(theta0 > 0, theta0, s)


def speed_scale(context) -> np.ndarray:
    """v_c per joint: max |q̇^d| of the context's reference, 1 (m/s | rad/s)
    where there is none or it is at rest."""
    ref = getattr(context, "reference", None)
    v = np.ones(context.n) if ref is None else np.max(np.abs(np.asarray(ref.dq, float)), axis=0)
    return np.where(v > 0, v, 1.0)
