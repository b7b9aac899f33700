"""Synchronized control of a parallel manipulator (thesis ch. 3, used in ch. 4).

Errors, thesis sign (e = q − q^d, actual minus desired), with the corrections
of docs/departures.md §1-§3:

* synchronization error (3.5)/(5.1), read with ė(t) as its first term::

      M(t) = I − J_p(q) (J_p^d)⁻¹,        ‖M‖∞ = max absolute row sum
      E(t) = M q̇^d / max(‖M‖∞, ζ)
      ε(t) = ė(t) + E(t)

  J_p = J_x⁻¹ (4.7) of the *measured* configuration (forward kinematics of
  the encoder reading: closure solve, :meth:`ControllerModel.jacobian_p`),
  J_p^d of the desired pose (``ReferenceSample.Jp``).
  ``zeta`` ζ = 1 by default (dimensionless: M is joint-to-joint). Then, as
  long as ‖M‖∞ ≤ 1 — everywhere near the path: ‖M‖∞ is of the order of the
  pose error over the link length, ~1e-3 — E = M q̇^d = (J_p^d − J_p) ẋ^d
  and ε = J_p(q) (ẋ − ẋ^d) exactly: the platform's velocity error reflected
  onto the joints, (3.4). A smaller ζ amplifies the Jacobian term by 1/ζ;
  the bound only caps E at |q̇^d| when the Jacobians differ by more than ζ.
* coupling error (3.6) e* = e + Γ ε;
* command vector (3.7) ū = q̇^d − Λ e*;
* r̄ := q̇ − ū = ė + Λ e* (not ė* + Λ e*, which it is only for Γ = 0:
  docs/departures.md §3).

Control law (3.10) as corrected (docs/departures.md §2; the form (5.7) prints)::

      τ = Ĥ(q) dū/dt + Ĉ(q, q̇) ū + Ĝ(q) − K_r r̄ − K_e e*

so that with an exact model the closed loop is (3.12),
H dr̄/dt + C r̄ + K_r r̄ + K_e e* = 0.

**How dū/dt is formed.** dū/dt = q̈^d − Λ ė*, and ė* = ė + Γ(ë + Ė) contains
the joint acceleration error. The controller never reads the plant's
velocity or acceleration; at each 1 kHz sample it forms

* ė̂ = the base class's ``error_velocity`` estimate: backward difference of
  the encoder-based error through the shared 200 Hz first-order low-pass
  (:class:`~prr_dyn.control.base.VelocityEstimator`; the sign flipped to
  e = y − q^d);
* ė*̂ = a second estimator of the same kind (``accel_cutoff_hz``, default
  200 Hz) applied to the coupling error ê*_k = e_k + Γ(ė̂_k + E_k) computed
  at each sample, i.e. a filtered difference of a filtered difference of
  the encoder signal: ë and Ė are never formed separately. For Γ = 0 this
  is the filtered difference of e, as the D-term of the PID/CT baselines;
* q̈^d: by default the mean desired acceleration over the hold interval,
  ``ReferenceSample.ddq_hold`` (as the computed-torque baseline;
  ``feedforward="sample"`` uses q̈^d(t_k)).

Then r̄ = ė̂ + Λ e* (the velocity q̇ = q̇^d + ė̂, consistent with the error
differences: see :mod:`prr_dyn.control.base` on why), dū/dt = q̈^d − Λ ė*̂,
and Ĉ is evaluated at the velocity estimate v̂ of the reading. Γ ≠ 0 feeds
the (one-sample-old, filtered) acceleration estimate back through −ĤΛΓë̂:
for ΛΓ ≪ 1 (0.06 below) this is a small, stable addition of inertia.

**Gains (SI).** The thesis's printed gains are in its DSP software's units
(docs/departures.md §7), but two ratios of them are dimensionless and are
kept: ΛΓ = 0.06 (Table 4.2 text: Λ = 0.06, Γ = 1.0; Table 5.1: Λ = 1.04,
Γ = 0.06 → 0.062; Table 5.3: 0.052) and K_e / (K_r Λ) = 2.2 / (15 · 1.04) =
0.141 (Table 5.1, A-S). One parameter, the bandwidth ω (rad/s), then places
the Γ = 0 loop linearized on the nominal inertia Ĥ₀ (Ĥ + armature at the
reference's start), Ĥ₀ ë + (Ĥ₀Λ + K_r) ė + (K_rΛ + K_e) e = 0, at a double
pole −ω in *every* mode::

      Λ = (2 − κ) ω I,   K_r = κ ω Ĥ₀,   K_e = (1 − κ)² ω² Ĥ₀,   Γ = 0.06 / Λ

so that this loop is Ĥ₀(ë + 2ωė + ω²e) = 0, the computed-torque
baseline's, whatever the coupling of Ĥ₀. κ = 0.6485 is the root of
(1 − κ)² = 0.141 κ (2 − κ) (the other root, 1.351, swaps the roles of Λ
and K_r Ĥ₀⁻¹). ω is chosen by the one tuning protocol, ``prr-dyn tune``
(:data:`TUNED_BANDWIDTH` on the P-R-R's ``prr-tuning``).

**Gain matrices (a change of the gain rule, not of the law (3.10)).**
K_r and K_e are symmetric positive-definite *matrices* (the thesis's are
diagonal); the stability argument of (3.12) holds for any SPD K_r, K_e.
The earlier rule, K_r = κ ω diag(Ĥ₀), K_e = (1 − κ)² ω² diag(Ĥ₀)
(``gain_inertia="diagonal"``), places the poles only where Ĥ₀ is nearly
diagonal: on a Gough-Stewart platform without drive armature the
eigenvalues of diag(Ĥ₀)^{-1/2} Ĥ₀ diag(Ĥ₀)^{-1/2} spread over 0.22-2.2, the
light modes get up to 4.5 ω, beyond what a 1 kHz loop holds, and the run
saturates the drives (``prr-dyn reproduce``, "Beyond the thesis"); on the
P-R-R (0.89-1.21 with its armature) the two rules nearly agree. Explicit
``lam`` (1/s), ``gamma`` (s), ``kr`` (N s/m), ``ke`` (N/m) — numbers or n
numbers, i.e. diagonal matrices — override the rule entry by entry.
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError, SingularConfiguration

from .base import (DEFAULT_VELOCITY_CUTOFF_HZ, Controller, ControllerContext, VelocityEstimator,
                   checked_bandwidth, feedforward_friction, gain_vector)

__all__ = ["SynchronizationError", "Synchronized", "make", "design_gains", "nominal_inertia",
           "TUNED_BANDWIDTH",
           "KAPPA", "LAMBDA_GAMMA", "DEFAULT_ZETA"]

#: K_r = κ m̂ ω: the root of (1 − κ)² = 0.141 κ(2 − κ), K_e/(K_rΛ) of Table 5.1.
KAPPA = 0.6485
#: ΛΓ (dimensionless) of the thesis's gains (ch. 4: 0.06 · 1.0; Table 5.1: 1.04 · 0.06).
LAMBDA_GAMMA = 0.06
#: ζ of (3.5)/(5.1) (dimensionless; see the module docstring).
DEFAULT_ZETA = 1.0
#: ω (rad/s) chosen by ``prr-dyn tune prr-tuning --controllers sync`` (the
#: one protocol, gain matrices ∝ Ĥ₀: grid point 19 of 24; max joint error
#: 0.0141 mm on the tuning triangle; ripple-limited above 446 rad/s (517 rad/s:
#: 61.9 N > 40 N)).
TUNED_BANDWIDTH = 286.4


def design_gains(inertia, bandwidth: float, *, kappa: float = KAPPA,
                 lambda_gamma: float = LAMBDA_GAMMA) -> dict:
    """Λ (1/s) and Γ (s) per joint, K_r (N s/m) and K_e (N/m) as n × n
    matrices, from the nominal inertia Ĥ₀ (n × n, kg; n masses for a
    diagonal one) and the bandwidth ω (rad/s): module docstring."""
    w = checked_bandwidth(bandwidth, "synchronized")
    if not (0 < kappa < 2):
        raise InputValueError(f"kappa must be in (0, 2), got {kappa!r}")
    H0 = np.asarray(inertia, float)
    H0 = np.diag(H0) if H0.ndim == 1 else 0.5 * (H0 + H0.T)
    if H0.ndim != 2 or H0.shape[0] != H0.shape[1] or not np.all(np.isfinite(H0)) \
            or np.linalg.eigvalsh(H0)[0] <= 0:
        raise InputValueError("the nominal inertia must be a symmetric positive-definite matrix")
    lam = np.full(H0.shape[0], (2.0 - kappa) * w)
    return {"lam": lam, "kr": kappa * w * H0, "ke": (1.0 - kappa) ** 2 * w ** 2 * H0,
            "gamma": lambda_gamma / lam}


class SynchronizationError:
    """ε = ė + E, E = (I − J_p (J_p^d)⁻¹) q̇^d / max(‖I − J_p (J_p^d)⁻¹‖∞, ζ):
    (3.5)/(5.1) with ė as the first term (docs/departures.md §1)."""

    def __init__(self, zeta: float = DEFAULT_ZETA):
        try:
            z = float(zeta)
        except (TypeError, ValueError):
            z = float("nan")             # not a number: the message below
        if not (np.isfinite(z) and z > 0):
            raise InputValueError(f"zeta must be > 0, got {zeta!r}")
        self.zeta = z

    def coupling_term(self, Jp, Jp_d, dq_d):
        """(E (n,), ‖I − J_p (J_p^d)⁻¹‖∞): the second term of (3.5)."""
        Jp, Jp_d = np.asarray(Jp, float), np.asarray(Jp_d, float)
        n = Jp.shape[0]
        try:
            A = np.linalg.solve(Jp_d.T, Jp.T).T          # J_p (J_p^d)⁻¹
        except np.linalg.LinAlgError:
            raise SingularConfiguration("desired Jacobian J_p^d is singular") from None
        M = np.eye(n) - A
        norm = float(np.abs(M).sum(axis=1).max())
        return M @ np.asarray(dq_d, float) / max(norm, self.zeta), norm

    def __call__(self, de, Jp, Jp_d, dq_d) -> np.ndarray:
        """ε (n,) from ė = q̇ − q̇^d (n,), J_p (measured), J_p^d, q̇^d."""
        E, _ = self.coupling_term(Jp, Jp_d, dq_d)
        return np.asarray(de, float) + E


def nominal_inertia(context: ControllerContext, rule: str = "matrix") -> np.ndarray:
    """Ĥ₀ = Ĥ + armature (n × n, kg) at the reference's first sample
    (``rule="diagonal"``: its diagonal only, the earlier rule)."""
    mech, ref = context.mech, context.reference
    q_a = ref.q[0] if ref is not None else mech.neutral[mech.idx_qa]
    H, _, _ = context.model.hcg(q_a, np.zeros(mech.n))
    H = np.array(H, float)
    if rule == "diagonal":
        return np.diag(np.diag(H))
    if rule != "matrix":
        raise InputValueError(f"gain_inertia must be 'matrix' or 'diagonal', got {rule!r}")
    return H


class Synchronized(Controller):
    """The synchronized law (3.10) as corrected (module docstring).

    Options: ``bandwidth`` ω (rad/s, default :data:`TUNED_BANDWIDTH`);
    ``lam`` Λ (1/s), ``gamma`` Γ (s), ``kr`` K_r (N s/m), ``ke`` K_e (N/m):
    numbers or n numbers (diagonal), override the bandwidth rule;
    ``gain_inertia`` "matrix" (default) | "diagonal": the rule's Ĥ₀; ``zeta`` ζ;
    ``accel_cutoff_hz`` the ė* estimator's low-pass; ``feedforward``
    "hold" | "sample"; ``velocity_cutoff_hz`` (base class);
    ``friction_feedforward`` (default False): True adds the declared drive
    friction f̂(v̂) at the velocity estimate
    (:func:`~prr_dyn.control.base.feedforward_friction`).
    """
    name = "sync"

    def __init__(self, context: ControllerContext, *, bandwidth=None, lam=None, gamma=None,
                 kr=None, ke=None, zeta: float = DEFAULT_ZETA,
                 accel_cutoff_hz: float = DEFAULT_VELOCITY_CUTOFF_HZ, feedforward: str = "hold",
                 gain_inertia: str = "matrix", friction_feedforward=False, **kw):
        super().__init__(context, **kw)
        #: the drive friction fed forward (a DriveFriction) or None
        self.friction = feedforward_friction(context, friction_feedforward)
        if feedforward not in ("hold", "sample"):
            raise InputValueError(f"feedforward must be 'hold' or 'sample', got {feedforward!r}")
        self.feedforward = feedforward
        n = self.n
        if bandwidth is None and None in (lam, kr, ke):
            bandwidth = TUNED_BANDWIDTH
        g = design_gains(nominal_inertia(context, gain_inertia), bandwidth) \
            if bandwidth is not None else {}
        self.bandwidth = None if bandwidth is None else float(bandwidth)
        self.gain_inertia = gain_inertia
        self.lam = gain_vector(lam if lam is not None else g["lam"], n, "lam")
        #: K_r, K_e (n × n): the rule's matrices, or diag(option)
        self.kr = np.diag(gain_vector(kr, n, "kr")) if kr is not None else g["kr"]
        self.ke = np.diag(gain_vector(ke, n, "ke")) if ke is not None else g["ke"]
        self.gamma = gain_vector(gamma if gamma is not None else
                                 (g["gamma"] if g else LAMBDA_GAMMA / np.maximum(self.lam, 1e-300)),
                                 n, "gamma")
        self.sync = SynchronizationError(zeta)
        self.estar_velocity = VelocityEstimator(self.dt, accel_cutoff_hz)
        self.last = {}

    # -- the errors of one sample ------------------------------------------------
    def errors(self, y, ref) -> dict:
        """e, ė̂, E, ε, e*, ė*̂, ū, dū/dt, r̄ (n,) at this sample (thesis sign);
        advances the error estimators (call once per sample)."""
        e = y - ref.q
        de = -self.error_velocity.update(ref.q - y)          # ė̂ (base estimator, sign flipped)
        Jp = self.model.jacobian_p(y)
        E, norm = self.sync.coupling_term(Jp, ref.Jp, ref.dq)
        eps = de + E                                          # (3.5)/(5.1)
        estar = e + self.gamma * eps                          # (3.6)
        destar = self.estar_velocity.update(estar)            # ė*̂: filtered difference of e*
        u = ref.dq - self.lam * estar                         # (3.7)
        ddq_d = ref.ddq_hold if self.feedforward == "hold" else ref.ddq
        du = ddq_d - self.lam * destar                        # dū/dt
        r = de + self.lam * estar                             # r̄ := q̇ − ū
        return {"e": e, "de": de, "E": E, "M_norm": norm, "eps": eps, "estar": estar,
                "destar": destar, "u": u, "du": du, "r": r}

    def _reset(self, t0, y0, ref0):
        e0 = y0 - ref0.q
        # ė̂(0) = 0 (base estimators start at rest); E at the first reading
        Jp = self.model.jacobian_p(y0)
        E, _ = self.sync.coupling_term(Jp, ref0.Jp, ref0.dq)
        self.estar_velocity.reset(e0 + self.gamma * E)
        self.last = {}

    def feedback(self, err) -> np.ndarray:
        """−K_r r̄ − K_e e* of (3.10)/(5.7)."""
        return -(self.kr @ err["r"]) - self.ke @ err["estar"]

    def compute(self, t, y, dy, ref):
        err = self.errors(y, ref)
        H, C, G = self.model.hcg(y, dy)
        tau = H @ err["du"] + C @ err["u"] + G + self.feedback(err)       # (3.10)
        if self.friction is not None:
            tau = tau + self.friction.force(dy)
        self.last = err
        return tau

    def gains(self) -> dict:
        return {"lambda_per_s": self.lam.tolist(), "gamma_s": self.gamma.tolist(),
                "kr_N_s_per_m": self.kr.tolist(), "ke_N_per_m": self.ke.tolist(),
                "gain_inertia": self.gain_inertia,
                "zeta": self.sync.zeta, "bandwidth_rad_s": self.bandwidth}


def make(context: ControllerContext, **options) -> Synchronized:
    """Registry factory: ``Synchronized(context, **options)``."""
    return Synchronized(context, **options)
