"""Synchronized control of a parallel manipulator (thesis ch. 3, used in ch. 4).

Errors, thesis sign (e = q − q^d, actual minus desired), with the corrections
of docs/departures.md §1-§3:

* synchronization error (3.5)/(5.1), with ė(t) as its first term::

      M(t) = I − J_p(q) (J_p^d)⁻¹,        ‖M‖∞ = max absolute row sum
      E(t) = M q̇^d / max(‖M‖∞, ζ)
      ε(t) = ė(t) + E(t)

  J_p = J_x⁻¹ (4.7) of the *measured* configuration
  (:meth:`ControllerModel.jacobian_p`), J_p^d of the desired pose
  (``ReferenceSample.Jp``); ζ dimensionless, default 1;
* coupling error (3.6) e* = e + Γ ε;
* command vector (3.7) ū = q̇^d − Λ e*;
* r̄ := q̇ − ū = ė + Λ e* (docs/departures.md §3).

Control law (3.10) as corrected (docs/departures.md §2; the form (5.7) prints)::

      τ = Ĥ(q) dū/dt + Ĉ(q, q̇) ū + Ĝ(q) − K_r r̄ − K_e e*

so that with an exact model the closed loop is (3.12),
H dr̄/dt + C r̄ + K_r r̄ + K_e e* = 0. The controller reads only the
encoders: ė̂ is the base class's ``error_velocity`` estimate, ė*̂ a second
estimator (``accel_cutoff_hz``) applied to the coupling error of each
sample, dū/dt = q̈^d − Λ ė*̂ with q̈^d the held-interval mean
(``feedforward="hold"``) or q̈^d(t_k) (``"sample"``), and Ĉ is evaluated
at the velocity estimate.

Gain rule (SI), from the bandwidth ω (rad/s) and the nominal inertia Ĥ₀
(Ĥ + armature at the reference's start, kg | kg·m²)::

      Λ = (2 − κ) ω I,   K_r = κ ω Ĥ₀,   K_e = (1 − κ)² ω² Ĥ₀,   Γ = 0.06 / Λ

which places the Γ = 0 loop linearized on Ĥ₀ at a double pole −ω in every
mode; ΛΓ = 0.06 and K_e/(K_rΛ) = 0.141 are the thesis's dimensionless
ratios (κ = :data:`KAPPA`). Units: Λ 1/s, Γ s, K_r N·s/m, K_e N/m
(N·m·s/rad, N·m/rad for revolute joints). The derivation, the options and
the choice of ω are in docs/controllers.md, "sync".

Without a bandwidth or gains (from the experiment or the caller) ω is the
mechanism's (:mod:`prr_dyn.control.gain_rule`), with the count gain of
one count δ of the reading: e* jumps by (1 + Γg)δ, ė̂ by gδ and ė*̂ by
g*(1 + Γg)δ (g, g* = (1 − α)/Δt of the two estimators, 1/s), so

      K_c = Ĥ₀ Λ g* D + K_r (g I + Λ D) + K_e D,     D = I + Γ g

(every term of the same sign in τ), and the force gains K_rΛ + K_e
(position) and Ĥ₀Λ + K_r (velocity) of the Γ = 0 loop.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from prr_dyn.errors import InputValueError

from . import gain_rule
from .base import (
    DEFAULT_VELOCITY_CUTOFF_HZ,
    ControllerContext,
    VelocityEstimator,
    checked_bandwidth,
    feedforward_friction,
    gain_units,
    gain_vector,
)
from .laws.controller import LawController
from .laws.sync import SynchronizedLaw
from .options import ControllerOptions, option, parse

__all__ = ["checked_zeta", "Synchronized", "make", "design_gains", "nominal_inertia",
           "rule_bandwidth", "SynchronizedOptions", "KAPPA", "LAMBDA_GAMMA", "DEFAULT_ZETA"]

#: K_r = κ m̂ ω: the root of (1 − κ)² = 0.141 κ(2 − κ), K_e/(K_rΛ) of Table 5.1.
KAPPA = 0.6485
#: ΛΓ (dimensionless) of the thesis's gains (ch. 4: 0.06 · 1.0; Table 5.1: 1.04 · 0.06).
LAMBDA_GAMMA = 0.06
#: ζ of (3.5)/(5.1) (dimensionless; see the module docstring).
DEFAULT_ZETA = 1.0


@dataclass(frozen=True)
class SynchronizedOptions(ControllerOptions):
    """Options of ``sync`` (:class:`~prr_dyn.control.synchronized.Synchronized`).

    bandwidth : float or None
        ω (rad/s); None: the mechanism's rule.
    lam, gamma, kr, ke : float, list of n floats or None
        Λ (1/s), Γ (s), K_r (N·s/m | N·m·s/rad), K_e (N/m | N·m/rad).
    zeta : float
        ζ of (3.5)/(5.1) (dimensionless).
    accel_cutoff_hz : float
        Cut-off of the ė* estimator (Hz).
    feedforward : {"hold", "sample"}
    gain_inertia : {"matrix", "diagonal"}
        Ĥ₀ of the gain rule.
    friction_feedforward : bool or DriveFriction
    """
    bandwidth: float | None = option(None, "number", "rad/s")
    lam: Any = option(None, "numbers", "1/s")
    gamma: Any = option(None, "numbers", "s")
    kr: Any = option(None, "numbers", "N·s/m | N·m·s/rad")
    ke: Any = option(None, "numbers", "N/m | N·m/rad")
    zeta: float = option(DEFAULT_ZETA, "number", none=False)
    accel_cutoff_hz: float = option(DEFAULT_VELOCITY_CUTOFF_HZ, "number", "Hz", none=False)
    feedforward: str = option("hold", "choice", choices=("hold", "sample"), none=False)
    gain_inertia: str = option("matrix", "choice", choices=("matrix", "diagonal"), none=False)
    friction_feedforward: Any = option(False, "any")
    controller = "sync"


def design_gains(inertia, bandwidth: float, *, kappa: float = KAPPA,
                 lambda_gamma: float = LAMBDA_GAMMA) -> dict:
    """The gains of the bandwidth rule (module docstring).

    Parameters
    ----------
    inertia : array_like, shape (n, n) or (n,)
        Nominal inertia Ĥ₀ (kg | kg·m²), symmetric positive definite; n
        masses for a diagonal one.
    bandwidth : float
        ω (rad/s), > 0.
    kappa : float, optional
        κ in (0, 2); default :data:`KAPPA`.
    lambda_gamma : float, optional
        ΛΓ (dimensionless); default :data:`LAMBDA_GAMMA`.

    Returns
    -------
    dict
        ``lam`` Λ (n,) (1/s), ``gamma`` Γ (n,) (s), ``kr`` K_r (n × n,
        N·s/m) and ``ke`` K_e (n × n, N/m).

    Raises
    ------
    InputValueError
        A non-positive or non-numeric ω (or one above
        :data:`~prr_dyn.control.base.MAX_BANDWIDTH`), κ outside (0, 2), or Ĥ₀ not symmetric positive
        definite.
    """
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


def checked_zeta(zeta) -> float:
    """ζ of (3.5)/(5.1) (dimensionless): a finite number > 0, else InputValueError."""
    try:
        z = float(zeta)
    except (TypeError, ValueError):
        z = float("nan")             # not a number: the message below
    if not (np.isfinite(z) and z > 0):
        raise InputValueError(f"zeta must be > 0, got {zeta!r}")
    return z


def nominal_inertia(context: ControllerContext, rule: str = "matrix",
                    H: np.ndarray | None = None) -> np.ndarray:
    """Ĥ₀ = Ĥ + armature (n × n, kg) at the reference's first sample
    (:func:`prr_dyn.control.gain_rule.start_inertia`, or ``H`` if given;
    ``rule="diagonal"``: its diagonal only)."""
    if rule not in ("matrix", "diagonal"):
        raise InputValueError(f"gain_inertia must be 'matrix' or 'diagonal', got {rule!r}")
    H = gain_rule.start_inertia(context) if H is None else np.asarray(H, float)
    return np.diag(np.diag(H)) if rule == "diagonal" else H


def rule_bandwidth(context: ControllerContext, estimator: VelocityEstimator,
                   estar_estimator: VelocityEstimator, gain_inertia: str = "matrix",
                   gamma=None, name: str = "sync") -> gain_rule.RuleChoice:
    """The gain rule's ω for the synchronized law and its adaptive forms
    (:func:`prr_dyn.control.gain_rule.choose`, module docstring): the gains
    of :func:`design_gains` on the ``gain_inertia`` rule's Ĥ₀, Γ = ``gamma``
    (s, n values) or ΛΓ = :data:`LAMBDA_GAMMA`, the estimators of ė and ė*
    (their gains g, g*, 1/s)."""
    H = gain_rule.start_inertia(context)
    Hg = nominal_inertia(context, gain_inertia, H)
    g, g2 = estimator.gain, estar_estimator.gain
    n = H.shape[0]

    def gains(w):
        d = design_gains(Hg, w)
        gam = d["gamma"] if gamma is None else gain_vector(gamma, n, "gamma")
        return np.diag(d["lam"]), d["kr"], d["ke"], np.diag(1.0 + gam * g)

    def count_gain(w):
        lam, kr, ke, D = gains(w)
        return H @ lam * g2 @ D + kr @ (g * np.eye(n) + lam @ D) + ke @ D

    def pd_gains(w):
        lam, kr, ke, _ = gains(w)
        return kr @ lam + ke, H @ lam + kr

    return gain_rule.choose(context, name, count_gain=count_gain, pd_gains=pd_gains,
                            crossover=2.0, estimator=estimator)


class Synchronized(LawController):
    """The synchronized law (3.10) as corrected (module docstring).

    Parameters
    ----------
    context : ControllerContext
        Mechanism, controller model, Δt (s), force limits, reference.
    bandwidth : float, optional
        ω of the gain rule (rad/s); without it, and unless ``lam``, ``kr``
        and ``ke`` are all given, the mechanism's (:func:`rule_bandwidth`).
    lam, gamma, kr, ke : float or array_like of n floats, optional
        Λ (1/s), Γ (s), K_r (N·s/m | N·m·s/rad), K_e (N/m | N·m/rad) as
        diagonal matrices, each overriding the rule.
    zeta : float, optional
        ζ of (3.5)/(5.1) (dimensionless), > 0; default 1.
    accel_cutoff_hz : float, optional
        Low-pass cut-off of the ė* estimator (Hz).
    feedforward : {"hold", "sample"}, optional
        q̈^d as the held-interval mean (default) or at t_k.
    gain_inertia : {"matrix", "diagonal"}, optional
        Ĥ₀ of the rule: the full matrix (default) or its diagonal.
    friction_feedforward : bool or DriveFriction, optional
        Add a drive friction f̂(v̂) at the velocity estimate
        (:func:`~prr_dyn.control.base.feedforward_friction`); default off.
    **kw
        ``velocity_cutoff_hz`` (Hz) of :class:`~prr_dyn.control.base.Controller`.

    Raises
    ------
    InputValueError
        An unknown ``feedforward`` or ``gain_inertia``, a non-positive ω or
        ζ, a negative or non-finite gain, or no friction to feed forward.
    """
    name = "sync"
    law_spec = SynchronizedLaw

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
        #: the ė* estimator's constants (its state is the law's)
        self.estar_velocity = VelocityEstimator(self.dt, accel_cutoff_hz)
        if bandwidth is None and None in (lam, kr, ke):
            self.rule = rule_bandwidth(context, self.error_velocity, self.estar_velocity,
                                       gain_inertia, gamma, self.name)
            bandwidth = self.rule.bandwidth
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
        #: ζ of (3.5)/(5.1) (dimensionless)
        self.zeta = checked_zeta(zeta)

    def gains(self) -> dict:
        f, c = gain_units(self.context.mech)
        return {"lambda_per_s": self.lam.tolist(), "gamma_s": self.gamma.tolist(),
                f"kr_{f}_s_per_{c}": self.kr.tolist(), f"ke_{f}_per_{c}": self.ke.tolist(),
                "gain_inertia": self.gain_inertia,
                "zeta": self.zeta, "bandwidth_rad_s": self.bandwidth}


def make(context: ControllerContext, **options: Any) -> Synchronized:
    """Registry factory: the options as :class:`SynchronizedOptions`
    (:func:`~prr_dyn.control.options.parse`), then :meth:`Synchronized.from_options`."""
    return Synchronized.from_options(context, parse(SynchronizedOptions, options, "sync"))


make.options_class = SynchronizedOptions  # type: ignore[attr-defined]  # read by registry.options
