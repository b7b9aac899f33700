"""Adaptive synchronized (A-S) control (thesis ch. 5) and adaptive control (Γ = 0).

Control law (5.7), with the errors of :mod:`prr_dyn.control.synchronized`
((5.1)-(5.4): ε, e*, ū, r̄ := q̇ − ū, the same estimators of ė, ė* and dū/dt)::

    τ = Y(q, q̇, ū, dū/dt) θ̂ + τ_fixed − K_r r̄ − K_e e*

where Y θ + τ_fixed = Ĥ dū/dt + Ĉ(q, q̇) ū + Ĝ is the Slotine-Li regressor
of the symbolic layer (``ControllerModel.slotine_li``) times the parameter
set's E, and τ_fixed = Y_π π_fixed + diag(armature) dū/dt is the part θ does
not change (the known armature, the rest of the model). θ defaults to the
experiment's parameter groups (``parameters`` of an experiment file; the
P-R-R presets give the thesis's (m_platform, m_link, m_bracket) with
θ̂(0) = (3.90, 0.32, 3.3) kg, :mod:`prr_dyn.thesis.experiments`), else one
mass per link with a mass (:func:`default_parameter_set`) from the model's
values; any :class:`~prr_dyn.identification.parameters.ParameterSet`
can be given (``parameter_set=``, ``theta0=``). ``friction=`` appends drive
friction coefficients (b, F_c, F_s) to θ, their columns Φ(v̂) F at the
velocity estimate v̂ (:func:`~prr_dyn.identification.friction.friction_set`).

Bounded-gain-forgetting estimator (5.8)-(5.10) in the composite form of
Slotine & Li (1989) (docs/departures.md §4, §9), continuous time::

    dθ̂/dt      = −P̄ (Y_dᵀ r̄ + Wᵀ R (W θ̂ + w₀ − τ_f))                (5.8)
    d(P̄⁻¹)/dt  = −λ(t) P̄⁻¹ + Wᵀ R W                                 (5.9)
    λ(t)       = λ₀ (1 − ‖S⁻¹P̄S⁻¹‖₂ / k₀)                            (5.10)

* Y_d = Y(q, q̇^d, q̇^d, q̈^d) E (+ Φ(q̇^d) F): the Slotine-Li regressor at
  the *measured* configuration and the *reference's* velocity and
  acceleration (``adaptation="desired"``, default; ``"measured"`` uses the
  control law's Y);
* W, w₀, τ_f: the prediction regressor, its θ-independent column and the
  applied force, through the low-pass F_m(s) = (λ_f/(s + λ_f))^m (m =
  ``filter_order``, default 2; :class:`prr_dyn.identification.regressor.FilteredRegressor`,
  the momentum form τ = d/dt(H q̇) − Cᵀq̇ + G): W θ + w₀ = τ_f, no q̈ needed;
  P̄ is γ×γ (γ estimated parameters), symmetric;
* S = diag(s), the parameter scale (``scale``; default
  :func:`parameter_scale`): the estimator runs on θ/s, P̄(0) = c S², and
  (5.10) bounds P̄' = S⁻¹P̄S⁻¹;
* R = ρ diag(K_r)⁻¹ (s/kg) weights the prediction error;
* after every update θ̂ is projected onto the physically consistent set of
  the parameter set (masses ≥ 0, pseudo-inertias ⪰ 0:
  :mod:`prr_dyn.identification.consistency`), a departure from the thesis;
* λ₀ is a rate (1/s): a per-sample factor f at Δt is −ln(f)/Δt; k₀ bounds
  ‖P̄'‖₂; P̄'(0) = c I, c = ``p0`` < k₀.

**Discretization (1 kHz).** At sample k, with Δt the period:

1. prediction data of the last hold interval [t_{k−1}, t_k): configuration
   q_m = (y_k + y_{k−1})/2, velocity v_m = (y_k − y_{k−1})/Δt and the force
   τ_{k−1} the drive held over it (clipped at the force limit; τ_{k−2} with
   ``delay=1``; through the assumed drive lag with ``drive_lag``). Y_p, Y_b
   at (q_m, v_m) go through the filter → W, w₀, τ_f (skipped at k = 0);
2. information matrix, exact for the forgetting: Q = P̄⁻¹,
   Q_k = e^{−λ_{k−1}Δt} Q_{k−1} + Δt WᵀRW with λ_{k−1} = λ₀ max(0, 1 −
   ‖P̄_{k−1}‖∞/k₀); P̄_k = Q_k⁻¹ (symmetrized). (5.10) uses the
   max-row-sum norm ‖P̄‖∞ ≥ ‖P̄‖₂ (no eigenvalue solve, the same λ in the
   compiled law :mod:`prr_dyn.control.laws`); ‖P̄‖₂ ≤ k₀ still holds, so P̄
   stays positive definite;
3. estimate, the prediction term implicit (backward Euler) and the tracking
   term explicit, in the scaled parameters ϑ = θ/s (W, Y_d times S; Q the
   information of ϑ)::

       (Q_k + Δt WᵀRW) ϑ_k = Q_k ϑ_{k−1} − Δt Y_dᵀ r̄ + Δt WᵀR (τ_f − w₀)

   θ̂_k = S ϑ_k, with Y_d, r̄ of sample k;
4. τ_k from (5.7) with θ̂_k.

``make_adaptive`` is the same controller with Γ = 0 ("adaptive control
without synchronization"); ``make_as`` the A-S law with Γ of the
synchronized gain rule (ΛΓ = 0.06). Gains K_r, K_e, Λ by the bandwidth rule
of :mod:`prr_dyn.control.synchronized`, at the mechanism's ω
(:func:`prr_dyn.control.synchronized.rule_bandwidth`, with Γ = 0 for
``adaptive``) when neither the experiment nor the caller gives gains. Why each of these choices, the
defaults' origin and the reports: docs/controllers.md, "as and adaptive".
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.identification.regressor import DEFAULT_FILTER_ORDER, FilteredRegressor
from prr_dyn.model.drive_lag import checked_lag, lag_coefficients

from .base import ControllerContext
from .estimator import BGFEstimator, parameter_scale, speed_scale
from .laws.adaptive import AdaptiveLaw
from .options import option, parse
from .synchronized import Synchronized, SynchronizedOptions

__all__ = ["AdaptiveSynchronized", "AdaptiveOptions", "BGFEstimator", "make_as", "make_adaptive",
           "default_parameter_set", "DEFAULT_LAMBDA0", "DEFAULT_K0", "DEFAULT_P0", "DEFAULT_FILTER"]

#: The ``friction`` option: None (θ as given), or friction coefficients
#: (b, F_c, F_s) estimated per actuated joint or shared by all, or per joint
#: only the terms the mechanism declares ("declared": e.g. b alone, so that
#: no estimated coefficient has its true value 0 on the projection's bound).
FRICTION_OPTIONS = (None, "per_joint", "shared", "declared")
#: The ``adaptation`` option: the tracking term of (5.8) with the desired
#: regressor Y_d (default) or the control law's measured Y.
ADAPTATION_REGRESSORS = ("desired", "measured")
#: λ₀ (1/s): per-sample forgetting factor 0.99 at 1 kHz (−ln 0.99 / 1 ms).
DEFAULT_LAMBDA0 = -np.log(0.99) / 1e-3
#: k₀ and c = P̄(0) (kg s²/m² for the thesis set): see the module docstring.
DEFAULT_K0 = 100.0
DEFAULT_P0 = 10.0
#: λ_f (1/s) of the prediction filter F(s) = λ_f/(s + λ_f).
DEFAULT_FILTER = 50.0
#: ρ: R = ρ diag(1/K_r) (see the module docstring).
DEFAULT_RHO = 1000.0


@dataclass(frozen=True)
class AdaptiveOptions(SynchronizedOptions):
    """Options of ``as`` and ``adaptive``
    (:class:`~prr_dyn.control.adaptive.AdaptiveSynchronized`; ``adaptive``
    refuses a non-zero ``gamma``), beside those of ``sync``.

    parameter_set : ParameterSet or None
        θ (default the experiment's, else one mass per link).
    theta0 : list of floats or None
        θ̂(0) (set units, kg for masses).
    lambda0 : float
        Forgetting rate λ₀ (1/s).
    k0, p0 : float
        Bound of ‖P̄'‖₂ and P̄'(0) = c I (dimensionless, scaled).
    filter : float
        λ_f of the prediction filter (1/s).
    weight : float, list of n floats or None
        R (s/kg); default ρ / diag(K_r).
    rho : float
        ρ of the default R.
    adapt : bool
        False freezes θ̂.
    theta_bounds : "default", (lower, upper) or None
        The projection after every update.
    friction : {None, "per_joint", "shared", "declared"}
        Also estimate drive friction.
    filter_order : {1, 2}
        Order of the prediction filter.
    scale : list of floats or None
        Parameter scale (set units).
    adaptation : {"desired", "measured"}
        Regressor of the tracking term of (5.8).
    delay : {0, 1}
        Samples of computation delay the prediction assumes.
    drive_lag : float
        The drive's current-loop time constant the prediction assumes (s).
    """
    parameter_set: Any = option(None, "any")
    theta0: Any = option(None, "numbers", "set units (kg)")
    lambda0: float = option(DEFAULT_LAMBDA0, "number", "1/s", none=False)
    k0: float = option(DEFAULT_K0, "number", none=False)
    p0: float = option(DEFAULT_P0, "number", none=False)
    filter: float = option(DEFAULT_FILTER, "number", "1/s", none=False)
    weight: Any = option(None, "numbers", "s/kg")
    rho: float = option(DEFAULT_RHO, "number", none=False)
    adapt: bool = option(True, "bool", none=False)
    theta_bounds: Any = option("default", "any")
    friction: str | None = option(None, "choice", choices=(None, "per_joint", "shared", "declared"))
    filter_order: int = option(DEFAULT_FILTER_ORDER, "int", none=False)
    scale: Any = option(None, "numbers", "set units")
    adaptation: str = option("desired", "choice", choices=("desired", "measured"), none=False)
    delay: int = option(0, "int", none=False)
    drive_lag: float = option(0.0, "number", "s", none=False)
    controller = "as"


def default_parameter_set(mech):
    """One mass (kg, geometry known) per moving link with a mass, named
    ``m_<link>`` (links fixed to the ground do not enter the dynamics)."""
    from prr_dyn.identification.parameters import link_inertia, mass_set
    groups = {f"m_{name}": (name,) for name, li in mech.description.inertials.items()
              if li.mass > 0 and mech.model.existFrame(name) and link_inertia(mech, name)[0] > 0}
    return mass_set(mech, groups)


class AdaptiveSynchronized(Synchronized):
    """A-S (5.7)-(5.10) (module docstring).

    The parameter set defaults to the experiment's (``parameters`` of an
    experiment file or preset), else one mass per link with a mass
    (:func:`default_parameter_set`).

    Parameters
    ----------
    context : ControllerContext
        Mechanism, controller model, Δt (s), force limits, experiment,
        reference.
    parameter_set : ParameterSet, optional
        The estimated parameters θ.
    theta0 : array_like, optional
        θ̂(0) in the set's units (kg for masses); default the experiment's
        ``theta0``, else the set's nominal values.
    lambda0 : float, optional
        Forgetting rate λ₀ (1/s), in [0, 1/Δt).
    k0, p0 : float, optional
        k₀, the bound of ‖P̄'‖₂, and c, P̄'(0) = c I, with 0 < c < k₀.
    filter : float, optional
        λ_f (1/s) of the prediction filter.
    weight : float or array_like of n floats, optional
        R (s/kg), ≥ 0; default ρ / diag(K_r).
    rho : float, optional
        ρ of the default R, > 0.
    adapt : bool, optional
        False freezes θ̂.
    theta_bounds : "default", (lower, upper) or None, optional
        "default" projects θ̂ onto the physically consistent set after every
        update (:class:`~prr_dyn.identification.consistency.ConsistencyProjection`);
        a box (set units) instead; None: no projection.
    friction : {None, "per_joint", "shared", "declared"}, optional
        Also estimate drive friction coefficients (b, F_c, F_s).
    filter_order : {1, 2}, optional
        Order m of the prediction filter.
    scale : array_like, optional
        Parameter scale s (set units); default :func:`parameter_scale`.
    adaptation : {"desired", "measured"}, optional
        The regressor of the tracking term of (5.8).
    delay : {0, 1}, optional
        Samples of computation delay the prediction assumes.
    drive_lag : float, optional
        The drive's current-loop time constant the prediction assumes (s).
    **kw
        The options of :class:`~prr_dyn.control.synchronized.Synchronized`
        (gains, ζ, estimators, feed-forward; ``friction_feedforward``
        feeds the declared friction forward and is refused together with
        ``friction``).

    Raises
    ------
    InputValueError
        An unknown option value, a θ̂(0) of the wrong size or not physically
        consistent, estimator constants out of range, a negative or
        non-finite weight, or friction both estimated and fed forward.
    """
    name = "as"
    law_spec = AdaptiveLaw

    def __init__(self, context: ControllerContext, *, parameter_set=None, theta0=None,
                 lambda0: float = DEFAULT_LAMBDA0, k0: float = DEFAULT_K0, p0: float = DEFAULT_P0,
                 filter: float = DEFAULT_FILTER, weight=None, rho: float = DEFAULT_RHO,
                 adapt: bool = True, theta_bounds="default", friction=None,
                 filter_order: int = DEFAULT_FILTER_ORDER, scale=None, adaptation: str = "desired",
                 delay: int = 0, drive_lag: float = 0.0, **kw):
        super().__init__(context, **kw)
        from prr_dyn.identification.consistency import ConsistencyProjection
        from prr_dyn.identification.friction import friction_set
        exp = context.experiment
        if parameter_set is None and exp is not None and hasattr(exp, "parameter_set"):
            parameter_set = exp.parameter_set(context.mech)
            if theta0 is None and parameter_set is not None:
                theta0 = exp.initial_estimate(parameter_set)
        self.pset = parameter_set if parameter_set is not None else default_parameter_set(context.mech)
        if theta0 is None:
            theta0 = self.pset.nominal
        theta0 = np.asarray(theta0, float).ravel()
        if friction not in FRICTION_OPTIONS:
            raise InputValueError(f"friction must be one of {list(FRICTION_OPTIONS)}, got {friction!r}")
        if friction is not None:
            if self.pset.has_friction:
                raise InputValueError(f"friction={friction!r}: the parameter set "
                                      f"{list(self.pset.names)} already has friction parameters")
            fset = friction_set(context.mech, shared=friction == "shared",
                                terms="declared" if friction == "declared" else None)
            if theta0.shape == (self.pset.size,):
                theta0 = np.concatenate([theta0, fset.nominal])
            self.pset = self.pset + fset
        if self.pset.has_friction and self.friction is not None:
            raise InputValueError("friction is estimated (in the parameter set) and fed forward "
                                  "(friction_feedforward): choose one")
        g = self.pset.size
        if theta0.shape != (g,):
            raise InputValueError(f"theta0 must have {g} entries ({', '.join(self.pset.names)}), "
                                  f"got {theta0.shape}")
        projection = None
        if isinstance(theta_bounds, str):
            if theta_bounds != "default":
                raise InputValueError(f"theta_bounds must be 'default', (lower, upper) or None, "
                                      f"got {theta_bounds!r}")
            projection, theta_bounds = ConsistencyProjection(self.pset), None
            if not projection.check(theta0):
                raise InputValueError(f"theta0 {list(theta0)} of {list(self.pset.names)} is not "
                                      "physically consistent (a negative mass or inertia)")
        scale = parameter_scale(self.pset, theta0, filter, speed_scale(context)) if scale is None \
            else scale
        self.estimator = BGFEstimator(theta0, p0=p0, k0=k0, lambda0=lambda0, dt=self.dt,
                                      bounds=theta_bounds, projection=projection, scale=scale)
        self.filter = FilteredRegressor(filter, self.dt, filter_order)
        if not (np.isfinite(rho) and rho > 0):
            raise InputValueError(f"rho must be > 0, got {rho!r}")
        R = (rho / np.maximum(np.diag(self.kr), 1e-300)) if weight is None else np.asarray(weight, float)
        self.R = np.broadcast_to(R, (self.n,)).astype(float).copy()
        if not (np.all(np.isfinite(self.R)) and np.all(self.R >= 0)):
            raise InputValueError(f"weight R must be >= 0 and finite, got {weight!r}")
        if adaptation not in ADAPTATION_REGRESSORS:
            raise InputValueError(f"adaptation must be one of {list(ADAPTATION_REGRESSORS)}, "
                                  f"got {adaptation!r}")
        #: the tracking term's regressor in (5.8): "desired" Y_d or "measured" Y
        self.adaptation = adaptation
        if isinstance(delay, bool) or delay not in (0, 1):
            raise InputValueError(f"delay must be 0 or 1 samples, got {delay!r}")
        #: samples of computation delay the prediction assumes (the drive
        #: holds τ_{k−1−delay} over [t_{k−1}, t_k))
        self.delay = int(delay)
        #: the drive's current-loop time constant T_a (s) the prediction assumes
        self.drive_lag = checked_lag(drive_lag, "drive_lag")
        self._lag_ab = lag_coefficients(self.drive_lag, self.dt)
        self.adapt = bool(adapt)
        self.lambda0, self.k0, self.p0, self.lam_f = float(lambda0), float(k0), float(p0), float(filter)
        self._E, self._pi_fixed = self.pset.E, self.pset.pi_fixed
        self._fmap = self.pset.friction if self.pset.has_friction else None
        self._hist = []

    # -- state ---------------------------------------------------------------------
    def _reset(self, t0, y0, ref0):
        self.estimator.reset()              # the reports' values until a run loads the law's
        self._hist = []

    def non_finite_message(self, t: float) -> str:
        est = self.estimator
        return (f"the estimator diverged (θ̂ not finite) at t = {t:.4f} s: its gains are too large "
                f"for this parameter set (p0 = {est.p0}, k0 = {est.k0})")

    @property
    def theta_hat(self) -> np.ndarray:
        """θ̂ (set units, kg for masses) at the end of the last run (θ̂(0) before one)."""
        return self.estimator.theta.copy()

    # -- reports -----------------------------------------------------------------
    @property
    def history(self) -> dict:
        """Per sample: t (s), theta_hat (N × γ, set units), P_norm (‖P̄'‖₂),
        P_min_eig (λ_min(P̄')), both by eigenvalues, P_bound (‖P̄'‖∞, the
        bound (5.10) uses), all of the scaled P̄' = S⁻¹P̄S⁻¹ (S = diag(s), the
        parameter scale); forgetting (λ(t), 1/s); projection_active (entries
        of θ̂ the box or the consistency projection changed); Q = P̄⁻¹ in the set's units
        (S⁻¹ Q' S⁻¹), Q_scaled = P̄'⁻¹ = Q' (the estimator's state)."""
        g = self.pset.size
        # rows of the Python loop, or the compiled loop's one (N, row) block
        h = np.vstack(self._hist) if self._hist else np.zeros((0, g + 4 + g * g))
        Qs = h[:, 4 + g:].reshape(-1, g, g)
        ev = np.linalg.eigvalsh(Qs) if len(Qs) else np.ones((0, g))
        inv = 1.0 / self.estimator.scale
        return {"t": h[:, 0], "theta_hat": h[:, 1:1 + g], "P_norm": 1.0 / ev[:, 0],
                "P_min_eig": 1.0 / ev[:, -1], "P_bound": h[:, 1 + g], "forgetting": h[:, 2 + g],
                "projection_active": h[:, 3 + g],
                "Q": Qs * np.outer(inv, inv), "Q_scaled": Qs, "names": list(self.pset.names)}

    def gains(self) -> dict:
        out = super().gains()
        out.update(lambda0_per_s=self.lambda0, k0=self.k0, p0=self.p0, filter_per_s=self.lam_f,
                   filter_order=self.filter.order,
                   weight_R_s_per_kg=self.R.tolist(), theta0_kg=self.estimator.theta0.tolist(),
                   parameters=list(self.pset.names))
        return out

    def diagnostics(self) -> dict:
        return {}

    def theta_true(self, plant_pi, plant_friction=None) -> np.ndarray:
        """The plant's θ: least squares of its π onto the set's mass rows and,
        for a set with friction, of its friction coefficients φ (n, 3)
        (``plant_friction``: a DriveFriction; None: no friction) onto F."""
        rows = np.arange(0, self._E.shape[0], 10)
        Em = self._E[rows]
        used = np.any(Em != 0, axis=1)
        A = Em[used]
        b = np.asarray(plant_pi, float)[rows][used] - self._pi_fixed[rows][used]
        if self._fmap is not None:
            phi = np.zeros(3 * self.n) if plant_friction is None else plant_friction.coefficients.ravel()
            A, b = np.vstack([A, self._fmap.F]), np.concatenate([b, phi])
        th, *_ = np.linalg.lstsq(A, b, rcond=None)
        return th

    def run_summary(self, run) -> dict:
        """``theta_hat``, ``theta_true`` (set units, keyed by name) and
        ``theta_error_percent`` (None where the plant's value is 0). The
        plant's friction: its ``friction``, else its viscous ``damping``."""
        from prr_dyn.model.friction import DriveFriction
        names = self.pset.names
        plant = run.setup.plant
        fr = getattr(plant, "friction", None)
        if fr is None and getattr(plant, "damping", None) is not None:
            fr = DriveFriction.make(self.n, viscous=plant.damping)
        th, tt = self.theta_hat, self.theta_true(plant.pi, fr)
        pct = [None if t == 0 else 100 * (h - t) / t for h, t in zip(th.tolist(), tt.tolist(), strict=True)]
        return {"theta_hat": dict(zip(names, th.tolist(), strict=True)),
                "theta_true": dict(zip(names, tt.tolist(), strict=True)),
                "theta_error_percent": dict(zip(names, pct, strict=True)),
                "theta0": dict(zip(names, self.estimator.theta0.tolist(), strict=True)),
                "P_norm_final": self.estimator.p_norm}


class Adaptive(AdaptiveSynchronized):
    """Adaptive control without synchronization: (5.7)-(5.10) with Γ = 0.

    Parameters
    ----------
    context : ControllerContext
        As for :class:`AdaptiveSynchronized`.
    **options
        The options of :class:`AdaptiveSynchronized`, without a non-zero
        ``gamma``.

    Raises
    ------
    InputValueError
        A non-zero ``gamma`` (use ``as``), or as for
        :class:`AdaptiveSynchronized`.
    """
    name = "adaptive"

    def __init__(self, context: ControllerContext, **options):
        if options.get("gamma") is not None and np.any(np.asarray(options["gamma"], float) != 0):
            raise InputValueError("the adaptive controller has Γ = 0; use --controller as for Γ ≠ 0")
        options["gamma"] = 0.0
        super().__init__(context, **options)


def make_as(context: ControllerContext, **options: Any) -> AdaptiveSynchronized:
    """Registry factory of ``as``: Γ by the synchronized gain rule (ΛΓ = 0.06);
    the options as :class:`AdaptiveOptions` (:func:`~prr_dyn.control.options.parse`)."""
    return AdaptiveSynchronized.from_options(context, parse(AdaptiveOptions, options, "as"))


def make_adaptive(context: ControllerContext, **options: Any) -> Adaptive:
    """Registry factory of ``adaptive``: Γ = 0 (enforced by :class:`Adaptive`);
    the options as :class:`AdaptiveOptions`."""
    return Adaptive.from_options(context, parse(AdaptiveOptions, options, "adaptive"))


make_as.options_class = AdaptiveOptions  # type: ignore[attr-defined]  # read by registry.options
make_adaptive.options_class = AdaptiveOptions  # type: ignore[attr-defined]
