"""Adaptive synchronized (A-S) control (thesis ch. 5) and adaptive control (Γ = 0).

Control law (5.7), with the errors of :mod:`prr_dyn.control.synchronized`
((5.1)-(5.4): ε, e*, ū, r̄ := q̇ − ū, the same estimators of ė, ė* and dū/dt)::

    τ = Y(q, q̇, ū, dū/dt) θ̂ + τ_fixed − K_r r̄ − K_e e*

where Y θ + τ_fixed = Ĥ dū/dt + Ĉ(q, q̇) ū + Ĝ is the Slotine-Li regressor
of the symbolic layer (``ControllerModel.slotine_li``) times the parameter
set's E, and τ_fixed = Y_π π_fixed + diag(armature) dū/dt is the part θ does
not change (the known armature, the rest of the model). θ defaults to the
thesis's (m_platform, m_link, m_bracket) (:func:`prr_dyn.identification.parameters.thesis_set`),
θ̂(0) = (3.90, 0.32, 3.3) kg; any :class:`~prr_dyn.identification.parameters.ParameterSet`
can be given (``parameter_set=``, ``theta0=``).

**Drive friction (beyond the thesis, which names it as future work in
§5.3).** ``friction="per_joint"`` or ``"shared"`` appends the friction
coefficients (b, F_c, F_s) of :func:`~prr_dyn.identification.friction.friction_set`
to θ (θ̂(0) of them: the declared friction, else 0); then
Y θ + τ_fixed = Ĥ dū/dt + Ĉ ū + Ĝ + Φ(v̂) F θ, the friction columns at the
*velocity estimate* v̂ of the reading (the velocity at which Ĉ is
evaluated), not at ū (q̇_r): the plant's friction acts at its velocity,
so with θ̂ = θ the law's friction term equals the plant's where v̂ = q̇;
with Φ(ū) a residual
r̄ᵀ(f(q̇) − f(ū)) would stay in V̇ (5.15), not sign-definite for Stribeck
friction, and the Coulomb switch tanh(v/ε) (ε = 1 mm/s) would act at the
zero crossings of ū instead of those of q̇. The price: at rest encoder
noise in v̂ flips tanh(v̂/ε) (the velocity quantum 1.5 mm/s exceeds ε), a
force ripple of ±F̂_c. The prediction term uses the interval's
difference velocity v_m, as Y_p and Y_b (:mod:`prr_dyn.identification.regressor`).
The consistency projection acts on the inertial part and clips friction
coefficients at 0. ``friction=None`` (default) is the thesis's law,
unchanged. ``friction_feedforward=True`` instead feeds the *declared*
friction forward, f̂(v̂) in τ_fixed (:func:`~prr_dyn.control.base.feedforward_friction`);
both at once are refused.

Bounded-gain-forgetting estimator (5.8)-(5.10) in the composite form of
Slotine & Li (1989) (docs/departures.md §4), continuous time::

    dθ̂/dt      = −P̄ (Y_dᵀ r̄ + Wᵀ R (W θ̂ + w₀ − τ_f))                (5.8)
    d(P̄⁻¹)/dt  = −λ(t) P̄⁻¹ + Wᵀ R W                                 (5.9)
    λ(t)       = λ₀ (1 − ‖S⁻¹P̄S⁻¹‖₂ / k₀)                            (5.10)

* Y_d = Y(q, q̇^d, q̇^d, q̈^d) E (+ Φ(q̇^d) F): the tracking term's regressor,
  the control law's Slotine-Li regressor at the *measured* configuration
  but the *reference's* velocity and acceleration (the desired compensation
  of Sadegh & Horowitz 1990; ``adaptation="desired"``, default). The
  control law (5.7) keeps the measured Y. ``adaptation="measured"`` puts
  the measured Y in (5.8) too (this module's earlier law): with encoder
  noise, dū/dt = q̈^d − Λė*̂ and r̄ = ė̂ + Λe* carry the same differentiated
  noise, so E[Yᵀr̄] ≠ 0 at rest (≈ −Λ H_θ E[ė̂²] for the mass columns) and
  the masses rise without any motion (docs/identification.md, "Why the
  estimates drifted"). With Y_d, V̇ (5.15) gains r̄ᵀ(Y − Y_d)θ̃, which
  vanishes with the tracking errors (Y − Y_d is linear in ė, e*, ė* for the
  inertial columns): V̇ ≤ 0 holds where ‖r̄‖ K_r dominates c‖θ̃‖‖(ė, e*, ė*)‖,
  a local statement (for the friction columns only where the velocity error
  is small against the smoothing ε);
* W, w₀, τ_f: the prediction regressor, its θ-independent column and the
  applied force, passed through the same low-pass F_m(s) = (λ_f/(s + λ_f))^m,
  order m = 2 by default (``filter_order``)
  (:class:`prr_dyn.identification.regressor.FilteredRegressor`, the momentum form
  τ = d/dt(H q̇) − Cᵀq̇ + G): W θ + w₀ = τ_f, no q̈ needed. With m = 1 the
  momentum H v of the differenced reading reaches W through F_1(s)·s, i.e.
  the encoder signal through F_1(s)s², whose gain grows as λ_f ω up to the
  Nyquist rate: quantization and noise then dominate W and w₀ (the
  armature's column), an errors-in-variables bias (+1005 % on m_link by
  least squares over a whole ch5-quad run). m = 2 bounds that gain by λ_f²
  (+7.7 %). P̄ is γ×γ (γ = number of estimated parameters), symmetric, not
  diagonal.
* S = diag(s): the parameter scale (``scale``; default
  :func:`parameter_scale`): the estimator runs on θ/s, i.e. P̄(0) = c S²
  and (5.10) bounds the scaled P̄' = S⁻¹P̄S⁻¹. The law is (5.8)-(5.10) with
  that P̄ (the same V, (5.15), in θ̃ᵀP̄⁻¹θ̃ = (θ̃/s)ᵀP̄'⁻¹(θ̃/s)). s = |θ̂(0)|
  makes P̄(0) a relative prior (each mass uncertain in proportion to its
  size); for parameters starting at 0 it is the size at which a unit of
  the parameter acts on W as a kilogram does: a mass m moving at v enters
  W as ≈ m λ_f v after a speed change, a viscous b as b v, a Coulomb F as
  F, hence s_b = λ_f, s_F = λ_f v_c. With c I in mixed units (kg and
  N s/m) the damping's information (R v² Δt per sample, ≈ 0.3 (m/s)² s/kg ×
  0.02) stayed far below its prior and b̂ did not move, the Coulomb
  coefficients took up the damping instead;
* R = ρ diag(K_r)⁻¹ (s/kg; the diagonal of the gain matrix K_r) weights the prediction error and gives (5.8)/(5.9)
  consistent units (with ρ = 1 the two terms of (5.8) are commensurate:
  r̄ ≈ Yθ̃/K_r where the feedback carries the model error). For Γ = 0 and
  τ_f = Wθ + w₀, V (5.12) = ½[r̄ᵀHr̄ + θ̃ᵀP̄⁻¹θ̃ + e*ᵀK_e e*] then has
  V̇ = −r̄ᵀK_r r̄ − e*ᵀΛK_e e* − ½θ̃ᵀWᵀRWθ̃ − ½λθ̃ᵀP̄⁻¹θ̃ ≤ 0 (5.15), for any ρ,
  while the projection onto the physically consistent set is inactive
  (it is not in the P̄⁻¹ metric, so the argument does not cover it).
  **Departure from the thesis (a projection, not a change of the law):**
  after every update θ̂ is projected onto the physically consistent set of
  the parameter set — masses ≥ 0, pseudo-inertias ⪰ 0 for full inertial
  sets (:mod:`prr_dyn.identification.consistency`) — for every parameter
  set, not only the thesis's (for which it is the clip θ̂ ≥ 0 it always had).
  Default ρ = 1000, k₀ = 100, c = 10 (kg s²/m² for masses), λ₀ = 10 s⁻¹,
  λ_f = 50 s⁻¹, from an estimator study (default plant and sensors; the
  multi-sine of :func:`prr_dyn.thesis.reproduce.excitation_reference` and the ch. 5
  presets): the tracking term's regressor carries the unfiltered q̈^d
  pulses of the trapezoids and the differentiated encoder noise through
  dū/dt, and with ρ = 1 it drove the estimates far off (−77 % on m_link on
  the multi-sine with k₀ρ = 10³); what sets the convergence rate along the
  weakest direction is the product k₀ρ (adaptation rate ≈ k₀ρ × the
  information rate, ≈ 4·10⁻⁵ s⁻¹ at ρ = 1 there): k₀ρ = 10⁵ reaches 0.01 %
  in 6 s with exact measurements.
* λ₀ is a rate (1/s): the thesis's per-sample factor 0.95-0.997 at 1 kHz is
  −ln(λ₀)/Δt = 3-51 s⁻¹; default 0.99 per sample ↔ 10.05 s⁻¹. k₀ bounds
  ‖P̄'‖₂ (spectral norm); P̄'(0) = c I, c = ``p0`` < k₀. The study that
  chose ρ, k₀, c, λ_f (above) ran with m = 1, the measured Y and S = I;
  with the present defaults the defaults were checked, not re-tuned
  (scripts/study_convergence.py): a larger k₀ makes the unexcited
  directions swing (k₀ = 10³: m_link −23 … +141 % on ch5-quad).

**Discretization (1 kHz).** At sample k, with Δt the period:

1. prediction data of the last hold interval [t_{k−1}, t_k): configuration
   q_m = (y_k + y_{k−1})/2, velocity v_m = (y_k − y_{k−1})/Δt (plain
   difference: second-order accurate at the interval's midpoint), and the
   force τ_{k−1} the drive held over it (clipped at the force limit, which
   the controller knows) — all three belong to t_{k−1/2}, so the sampled
   momentum identity is consistent and the Tustin filter integrates the
   piecewise-constant force exactly. Y_p, Y_b at (q_m, v_m) go through the
   filter → W, w₀, τ_f (skipped at k = 0);
2. information matrix, exact for the forgetting: Q = P̄⁻¹,
   Q_k = e^{−λ_{k−1}Δt} Q_{k−1} + Δt WᵀRW with λ_{k−1} = λ₀ max(0, 1 −
   ‖P̄_{k−1}‖∞/k₀); P̄_k = Q_k⁻¹ (symmetrized). (5.10) is evaluated with the
   max-row-sum norm ‖P̄‖∞ in place of ‖P̄‖₂: for symmetric P̄ it is an upper
   bound, ‖P̄‖₂ ≤ ‖P̄‖∞ (equal for P̄ = c I, e.g. at t = 0), found without an
   eigenvalue solve, so the compiled law (:mod:`prr_dyn.control.laws`) and
   this reference compute the same λ. The guarantee holds with it: λ > 0
   only while ‖P̄‖₂ ≤ ‖P̄‖∞ < k₀, Q_k ⪰ e^{−λΔt}Q_{k−1} gives
   ‖P̄_k‖₂ ≤ e^{λΔt}‖P̄_{k−1}‖₂ ≤ p e^{λ₀Δt(1 − p/k₀)} at p = ‖P̄_{k−1}‖₂, and
   that map is monotone on [0, k₀] for λ₀Δt < 1 with fixed point k₀, so
   ‖P̄‖₂ ≤ k₀ and P̄ stays positive definite (forgetting only stops
   earlier when P̄ is far from a multiple of I);
3. estimate, the prediction term implicit (backward Euler, unconditionally
   stable) and the tracking term explicit, in the scaled parameters
   ϑ = θ/s (W, Y_d times S; Q the information of ϑ)::

       (Q_k + Δt WᵀRW) ϑ_k = Q_k ϑ_{k−1} − Δt Y_dᵀ r̄ + Δt WᵀR (τ_f − w₀)

   θ̂_k = S ϑ_k, with Y_d, r̄ of sample k (Y_d at θ-independent arguments
   q̂, q̇^d, q̈^d);
4. τ_k from (5.7) with θ̂_k.

**Computation delay** (``delay`` 0 or 1 samples, default 0). A drive that
applies the force one sample late (the ``lab`` plant) held τ_{k−2}, not
τ_{k−1}, over [t_{k−1}, t_k); step 1 then pairs the interval with the wrong
force, an error ≈ Δt dτ_f/dt in the prediction that biases the estimate
(on the lab plant b −24 … −10 %, m_bracket +14 %: docs/identification.md).
``delay=1`` pairs τ_{k−2} (0 at k = 1, the drive's initial hold); the
control law (5.7) is unchanged by it. **Drive lag** (``drive_lag`` T_a, s,
default 0): a drive whose current loop lags (``PlantConfig.drive_lag``)
applies over the interval the lag's mean of the force it received; with
``drive_lag`` the prediction pairs the interval with that mean, running the
same lag (:func:`prr_dyn.model.drive_lag.lag_step`, from 0 at the first
interval) on the force it pairs.

``make_adaptive`` is the same controller with Γ = 0 ("adaptive control
without synchronization", the thesis's comparison); ``make_as`` the A-S
law with Γ of the synchronized gain rule (ΛΓ = 0.06). Gains K_r, K_e, Λ by
the bandwidth rule of :mod:`prr_dyn.control.synchronized`, ω tuned by
``prr-dyn tune prr-tuning --controllers as adaptive``.

After a run, :meth:`AdaptiveSynchronized.run_summary` adds ``theta_hat``
(final estimate) and ``theta_true`` (the plant's masses: least squares of
the plant's π onto the set's mass rows, e.g. 4.891 kg for the platform
with the 0.846 kg payload) to the runner's JSON, objects keyed by
parameter name (kg); ``history`` holds θ̂, ‖P̄‖₂, λ_min(P̄), λ(t) and
Q = P̄⁻¹ per sample.
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError

from prr_dyn.identification.regressor import DEFAULT_FILTER_ORDER, FilteredRegressor
from prr_dyn.model.drive_lag import checked_lag, lag_coefficients, lag_step

from .base import ControllerContext
from .estimator import BGFEstimator, parameter_scale, speed_scale
from .synchronized import Synchronized

__all__ = ["AdaptiveSynchronized", "BGFEstimator", "make_as", "make_adaptive", "THETA0",
           "default_parameter_set",
           "TUNED_BANDWIDTH_AS", "TUNED_BANDWIDTH_ADAPTIVE", "DEFAULT_LAMBDA0", "DEFAULT_K0",
           "DEFAULT_P0", "DEFAULT_FILTER"]

#: The ``friction`` option: None (θ as given), or friction coefficients
#: (b, F_c, F_s) estimated per actuated joint or shared by all, or per joint
#: only the terms the mechanism declares ("declared": e.g. b alone, so that
#: no estimated coefficient has its true value 0 on the projection's bound).
FRICTION_OPTIONS = (None, "per_joint", "shared", "declared")
#: The ``adaptation`` option: the tracking term of (5.8) with the desired
#: regressor Y_d (default) or the control law's measured Y.
ADAPTATION_REGRESSORS = ("desired", "measured")
#: θ̂(0) of the thesis's experiments (ch. 5.4): m_platform, m_link, m_bracket (kg).
THETA0 = (3.90, 0.32, 3.3)
#: λ₀ (1/s): per-sample forgetting factor 0.99 at 1 kHz (−ln 0.99 / 1 ms).
DEFAULT_LAMBDA0 = -np.log(0.99) / 1e-3
#: k₀ and c = P̄(0) (kg s²/m² for the thesis set): see the module docstring.
DEFAULT_K0 = 100.0
DEFAULT_P0 = 10.0
#: λ_f (1/s) of the prediction filter F(s) = λ_f/(s + λ_f).
DEFAULT_FILTER = 50.0
#: ρ: R = ρ diag(1/K_r) (see the module docstring).
DEFAULT_RHO = 1000.0
#: ω (rad/s) chosen by ``prr-dyn tune prr-tuning --controllers as adaptive``
#: (the one protocol, gain matrices ∝ Ĥ₀: grid point 18 of 24 for both; max
#: joint error 0.0153 mm (as), 0.0148 mm (adaptive) on the tuning triangle;
#: ripple-limited above 446 rad/s; the error is at the encoder-noise floor
#: from ~200 rad/s on).
TUNED_BANDWIDTH_AS = 247.1
TUNED_BANDWIDTH_ADAPTIVE = 247.1


def _is_prr(mech) -> bool:
    """Whether ``mech`` has the links of the thesis's parameter groups."""
    from prr_dyn.identification.parameters import THESIS_GROUPS
    links = {f.name for f in mech.model.frames}
    return all(l in links for ls in THESIS_GROUPS.values() for l in ls)


def default_parameter_set(mech):
    """One mass (kg, geometry known) per link with a mass, named ``m_<link>``."""
    from prr_dyn.identification.parameters import mass_set
    groups = {f"m_{name}": (name,) for name, li in mech.description.inertials.items()
              if li.mass > 0 and mech.model.existFrame(name)}
    return mass_set(mech, groups)


class AdaptiveSynchronized(Synchronized):
    """A-S (5.7)-(5.10) (module docstring). Options as
    :class:`~prr_dyn.control.synchronized.Synchronized` plus
    ``parameter_set`` (a ParameterSet; default the thesis set), ``theta0``
    (kg), ``lambda0`` (1/s), ``k0``, ``p0``, ``filter`` λ_f (1/s), ``weight``
    R (s/kg; number or n numbers; default ρ/K_r), ``rho`` ρ (default 1000),
    ``adapt`` (False freezes θ̂),
    ``theta_bounds``: ``"default"`` projects θ̂ onto the physically
    consistent set of the parameter set after every update (masses ≥ 0 kg;
    pseudo-inertias ⪰ 0 for full inertial sets:
    :class:`~prr_dyn.identification.consistency.ConsistencyProjection`; for
    the thesis set exactly the box masses ≥ 0); a (lower, upper) box instead;
    ``None`` switches the projection off; ``friction`` None | "per_joint" |
    "shared" | "declared": estimate the drive friction too (module docstring;
    "declared": per joint, the terms the mechanism declares);
    ``friction_feedforward`` (Synchronized's option) feeds the declared
    friction forward instead (then it is also in the prediction's known
    part w₀); ``filter_order`` m (1 | 2) of the prediction filter;
    ``adaptation`` "desired" | "measured" (the tracking term's regressor);
    ``scale`` the parameter scale s (default :func:`parameter_scale`);
    ``delay`` the samples of computation delay the prediction assumes,
    ``drive_lag`` the drive's current-loop time constant (s) it assumes.

    The parameter set defaults to the experiment's (``parameters`` of an
    experiment file), else the thesis set on the P-R-R, else one mass per
    link with a mass (:func:`default_parameter_set`)."""
    name = "as"

    def __init__(self, context: ControllerContext, *, parameter_set=None, theta0=None,
                 lambda0: float = DEFAULT_LAMBDA0, k0: float = DEFAULT_K0, p0: float = DEFAULT_P0,
                 filter: float = DEFAULT_FILTER, weight=None, rho: float = DEFAULT_RHO,
                 adapt: bool = True, theta_bounds="default", friction=None,
                 filter_order: int = DEFAULT_FILTER_ORDER, scale=None, adaptation: str = "desired",
                 delay: int = 0, drive_lag: float = 0.0, **kw):
        super().__init__(context, **kw)
        from prr_dyn.identification.consistency import ConsistencyProjection
        from prr_dyn.identification.friction import friction_set
        from prr_dyn.identification.parameters import thesis_set
        exp = context.experiment
        if parameter_set is None and exp is not None and hasattr(exp, "parameter_set"):
            parameter_set = exp.parameter_set(context.mech)
            if theta0 is None and parameter_set is not None:
                theta0 = exp.initial_estimate(parameter_set)
        thesis = parameter_set is None and _is_prr(context.mech)
        self.pset = thesis_set(context.mech) if thesis else \
            (parameter_set if parameter_set is not None else default_parameter_set(context.mech))
        if theta0 is None:
            theta0 = THETA0 if thesis else self.pset.nominal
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
        self._arm = self.model.armature
        c = self.model.res.compiled
        self._Yp, self._Yb = c.Y_momentum, c.Y_momentum_bias
        self._hist = []

    # -- state ---------------------------------------------------------------------
    def _reset(self, t0, y0, ref0):
        super()._reset(t0, y0, ref0)
        self.estimator.reset()
        self.filter.reset()
        self._y_prev = None
        self._tau_prev = None
        self._tau_prev2 = None
        self._lag = np.zeros(self.n)        # the assumed drive lag's output at the sample
        self._hist = []

    @property
    def theta_hat(self) -> np.ndarray:
        return self.estimator.theta.copy()

    # -- one sample -------------------------------------------------------------
    def _prediction(self, y):
        """(W, τ_f − w₀) of the last hold interval (step 1), or (None, None)."""
        if self._y_prev is None:
            return None, None
        qm = 0.5 * (y + self._y_prev)
        vm = (y - self._y_prev) / self.dt
        q = self.model.closure(qm).copy()
        Yp, Yb = self._Yp(q, vm), self._Yb(q, vm)
        YbE = Yb @ self._E
        if self._fmap is not None:          # friction: algebraic in v, filtered as the bias
            YbE = YbE + self._fmap.regressor(vm)
        fixed_b = Yb @ self._pi_fixed
        if self.friction is not None:       # declared friction fed forward: known, in w₀
            fixed_b = fixed_b + self.friction.force(vm)
        Ap = np.column_stack([Yp @ self._E, Yp @ self._pi_fixed + self._arm * vm])
        Ab = np.column_stack([YbE, fixed_b])
        applied, self._lag = lag_step(self._tau_prev2 if self.delay else self._tau_prev, self._lag,
                                      *self._lag_ab)
        Wa, tf = self.filter.update(Ap, Ab, applied)
        g = self.pset.size
        return Wa[:, :g], tf - Wa[:, g]

    def _desired_regressor(self, y, ref):
        """Y_d of the adaptation's tracking term: the Slotine-Li regressor at
        the measured configuration with the reference's velocity and
        acceleration, Y(q, q̇^d, q̇^d, q̈^d) E + Φ(q̇^d) F (module
        docstring, the item on Y_d)."""
        ddq_d = ref.ddq_hold if self.feedforward == "hold" else ref.ddq
        Yd = self.model.slotine_li(y, ref.dq, ref.dq, ddq_d) @ self._E
        if self._fmap is not None:
            Yd = Yd + self._fmap.regressor(ref.dq)
        return Yd

    def compute(self, t, y, dy, ref):
        err = self.errors(y, ref)
        Ypi = self.model.slotine_li(y, dy, err["u"], err["du"])
        Y = Ypi @ self._E
        if self._fmap is not None:          # friction columns at the velocity estimate v̂
            Y = Y + self._fmap.regressor(dy)
        fixed = Ypi @ self._pi_fixed + self._arm * err["du"]
        if self.friction is not None:       # declared friction fed forward
            fixed = fixed + self.friction.force(dy)
        # after the regressor at y: the closure at the interval's midpoint is
        # then the warm start of the next sample's, half a sample closer
        Ya = Y if self.adaptation == "measured" else self._desired_regressor(y, ref)
        W, rhs = self._prediction(y)
        est = self.estimator
        if self.adapt:
            est.update(Ya, err["r"], W, rhs, self.R)
        theta = est.theta
        tau = Y @ theta + fixed + self.feedback(err)                       # (5.7)
        lim = self.force_limit
        self._tau_prev2 = np.zeros(self.n) if self._tau_prev is None else self._tau_prev
        self._tau_prev = np.minimum(np.maximum(tau, -lim), lim)
        self._y_prev = y.copy()
        self._hist.append(np.concatenate([[t], theta, [est.p_bound, est.lam, est.active if self.adapt else 0],
                                          est.Q.ravel()]))
        self.last = err
        return tau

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
        pct = [None if t == 0 else 100 * (h - t) / t for h, t in zip(th.tolist(), tt.tolist())]
        return {"theta_hat": dict(zip(names, th.tolist())),
                "theta_true": dict(zip(names, tt.tolist())),
                "theta_error_percent": dict(zip(names, pct)),
                "theta0": dict(zip(names, self.estimator.theta0.tolist())),
                "P_norm_final": self.estimator.p_norm}


class Adaptive(AdaptiveSynchronized):
    """Adaptive control without synchronization: (5.7)-(5.10) with Γ = 0
    (enforced: a ``gamma`` option is refused)."""
    name = "adaptive"

    def __init__(self, context: ControllerContext, **options):
        if options.get("gamma") is not None and np.any(np.asarray(options["gamma"], float) != 0):
            raise InputValueError("the adaptive controller has Γ = 0; use --controller as for Γ ≠ 0")
        options["gamma"] = 0.0
        super().__init__(context, **options)


def make_as(context: ControllerContext, **options) -> AdaptiveSynchronized:
    """Registry factory of ``as``: Γ by the synchronized gain rule (ΛΓ = 0.06)."""
    options.setdefault("bandwidth", TUNED_BANDWIDTH_AS if options.get("kr") is None else None)
    return AdaptiveSynchronized(context, **options)


def make_adaptive(context: ControllerContext, **options) -> Adaptive:
    """Registry factory of ``adaptive``: Γ = 0 (enforced by :class:`Adaptive`)."""
    options.setdefault("bandwidth", TUNED_BANDWIDTH_ADAPTIVE if options.get("kr") is None else None)
    return Adaptive(context, **options)
