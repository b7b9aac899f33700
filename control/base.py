"""The controller interface shared by every controller of prr_dyn.

A controller is a discrete-time system driven by the simulator
(:class:`prr_dyn.simulation.simulator.Simulator`) or by real hardware at a fixed
sample period Δt (1 ms in the thesis):

    ctrl = make("pid", context)          # prr_dyn.control.registry
    ctrl.reset(t0, y0, ref0)             # first encoder reading and reference sample
    for each sample k:  τ_k = ctrl.step(t_k, y_k, ref_k)

* ``y_k`` (n,) are encoder positions of the actuated joints (m | rad), as
  measured (quantized, noisy). Nothing else of the plant is visible.
* ``ref_k`` is a :class:`prr_dyn.reference.trajectory.ReferenceSample`: desired joint
  q, q̇, q̈ and task x, ẋ, ẍ and J_p^d = J_p at the desired pose (4.7), i.e.
  everything the synchronization errors (3.5)/(5.1) and (6.15)-(6.19) need
  on the reference side.
* τ_k (n,) are actuator forces (N | N m), held over [t_k, t_{k+1}); the
  drive clips them at ``context.force_limit`` (the controller knows the
  limit, e.g. for anti-windup).

Velocities are formed by the controller, from the encoder readings only
(:class:`VelocityEstimator`: backward difference through a first-order
low-pass, the same default for every controller so that comparisons are
fair): ``dy`` = v̂ of the reading, and ``self.error_velocity`` the same
estimator applied to the error e = q_d − y. A D-term should use the latter
("derivative of the error"): the backward difference of a perfectly tracked
reference is q̇_d at t_k − Δt/2 (and lags more through the filter), so
comparing v̂ with q̇_d(t_k) would feed back a spurious error of about
½ q̈_d Δt wherever the reference accelerates; differencing e treats q_d and
y alike, and e ≡ 0 gives ė̂ ≡ 0. A controller that needs q̈ (the synchronized law's dū/dt contains ë,
docs/departures.md §3) must form it likewise, e.g. by a second estimator on
the velocity estimate, and say so.

Model queries come through :class:`ControllerModel` (docs/architecture.md, "Simulation and control": no
Pinocchio in the controllers): H, C, G of the *controller's* model (URDF +
armature, no damping, no payload; another π can be given), the Slotine-Li
regressor Y(q, q̇, u, u̇) of (5.7), the task pose and Jacobian of the
measured configuration (forward kinematics: closure solve warm-started from
the previous sample), J_p = J_x⁻¹ (4.7), all compiled CasADi calls.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from prr_dyn.errors import ClosureError, InputValueError, SingularConfiguration
from prr_dyn.model.encoders import SensorConfig
from prr_dyn.model.friction import DriveFriction

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from prr_dyn.model.mechanism import Mechanism
    from prr_dyn.reference.trajectory import Reference, ReferenceSample
    from prr_dyn.symbolic.resources import Resources

__all__ = ["Controller", "ControllerContext", "ControllerModel", "ControlTask", "VelocityEstimator",
           "ZeroController", "DEFAULT_VELOCITY_CUTOFF_HZ", "gain_vector", "checked_bandwidth",
           "feedforward_friction"]

#: Cut-off of the velocity estimator's low-pass (Hz); why 200 Hz:
#: docs/controllers.md, "Shared pieces".
DEFAULT_VELOCITY_CUTOFF_HZ = 200.0


def gain_units(mech: Mechanism) -> tuple[str, str]:
    """The (effort, coordinate) unit names in the keys of
    :meth:`Controller.gains`, by the drives' joint type: ``("N", "m")`` when
    every drive is prismatic, ``("Nm", "rad")`` (N·m per rad) when every
    drive is revolute, ``("N_or_Nm", "m_or_rad")`` for a mix (each joint's
    gain in its own SI unit)."""
    revolute = np.asarray(mech.revolute_v)[mech.idx_a]
    if not revolute.any():
        return "N", "m"
    if revolute.all():
        return "Nm", "rad"
    return "N_or_Nm", "m_or_rad"


#: Largest closed-loop bandwidth accepted (rad/s): far beyond the Nyquist
#: frequency of any sampled controller here (π/Δt = 3.1e3 rad/s at 1 kHz),
#: and small enough that the gains m ω³ stay in floating-point range for
#: every inertia the loader accepts (≤ 1e150 kg m², validation.H_MAX).
MAX_BANDWIDTH = 1e6


def checked_bandwidth(value: Any, controller: str) -> float:
    """A closed-loop bandwidth ω (rad/s): a number in (0, :data:`MAX_BANDWIDTH`],
    else InputValueError."""
    try:
        w = float(value)
    except (TypeError, ValueError):
        w = float("nan")                 # not a number ("x", [1, 2], None): the message below
    if not (np.isfinite(w) and 0 < w <= MAX_BANDWIDTH):
        raise InputValueError(f"{controller} bandwidth must be > 0 and <= {MAX_BANDWIDTH:.0e} rad/s, "
                              f"got {value!r}")
    return w


def gain_vector(value: ArrayLike, n: int, name: str) -> np.ndarray:
    """A gain as an (n,) vector (a scalar is repeated); finite and >= 0."""
    try:
        a = np.asarray(value, float)
    except (TypeError, ValueError):      # not numbers ("x", {"k": 1}, ragged lists): the message below
        a = np.full(n, np.nan)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0):
        raise InputValueError(f"gain {name} must be a number or {n} numbers, finite and >= 0, "
                              f"got {value!r}")
    return a


def feedforward_friction(context: ControllerContext, option: bool | DriveFriction | None) -> DriveFriction | None:
    """The drive friction a model-based controller feeds forward, f̂(v̂) added
    to its force (the ``friction_feedforward`` option of ct, sync, as,
    adaptive, cs): ``False``/None → None (the thesis's controllers: off);
    ``True`` → the declared friction of the controller's model
    (``ControllerModel.friction``), else of the mechanism
    (``mech.drive_friction``); a :class:`~prr_dyn.model.friction.DriveFriction`
    → that one. Evaluated at the velocity estimate v̂ of the reading (the
    plant's friction acts at the plant's velocity, which v̂ estimates; see
    docs/identification.md)."""
    if option is None or option is False:
        return None
    if option is True:
        fr = getattr(context.model, "friction", None) or getattr(context.mech, "drive_friction", None)
        if fr is None:
            raise InputValueError(f"friction_feedforward: {context.mech.name} declares no drive "
                                  "friction (and the controller's model has none)")
        return fr
    if isinstance(option, DriveFriction):
        if option.n != context.n:
            raise InputValueError(f"friction_feedforward: a friction of {option.n} drives for "
                                  f"{context.n} actuated joints")
        return option
    raise InputValueError(f"friction_feedforward must be True, False or a DriveFriction, got {option!r}")


class VelocityEstimator:
    """v̂_k = α v̂_{k−1} + (1 − α)(y_k − y_{k−1})/Δt, α = exp(−2π f_c Δt).

    ``cutoff_hz = inf`` gives the plain backward difference. Started at rest
    (v̂ = 0 at the first reading)."""

    y: Any          # last reading (n,), None until reset()
    v: Any          # estimate (n,), None until reset()

    def __init__(self, dt: float, cutoff_hz: float = DEFAULT_VELOCITY_CUTOFF_HZ) -> None:
        if not (cutoff_hz > 0):
            raise InputValueError(f"velocity cut-off must be > 0 Hz, got {cutoff_hz!r}")
        self.dt = dt
        #: the low-pass cut-off f_c (Hz; inf for the plain difference)
        self.cutoff_hz = float(cutoff_hz)
        self.alpha = 0.0 if np.isinf(cutoff_hz) else float(np.exp(-2 * np.pi * cutoff_hz * dt))
        self._gain = (1.0 - self.alpha) / dt
        self.y = None
        self.v = None

    @property
    def gain(self) -> float:
        """g = (1 − α)/Δt (1/s): the jump of v̂ per unit step of the reading."""
        return self._gain

    def reset(self, y0: ArrayLike) -> None:
        """Start at rest (v̂ = 0) at the reading ``y0`` (m | rad)."""
        self.y = np.array(y0, float)
        self.v = np.zeros_like(self.y)

    def update(self, y: np.ndarray) -> np.ndarray:
        """The new estimate (a new array) from the reading y."""
        self.v = self.alpha * self.v + self._gain * (y - self.y)
        self.y = y.copy()
        return self.v


class ControllerModel:
    """The controller's model of the plant, as compiled model queries.

    ``ControllerModel(mech, armature, pi=None, resources=None, friction=None)``:
    ``mech`` the mechanism; ``resources`` its compiled functions (default
    :func:`prr_dyn.symbolic.resources.resources`); ``pi`` the inertial
    parameters the controller believes (10 per body; default: the URDF's);
    ``armature`` (n,) the reflected motor inertias it knows (kg | kg·m²,
    added to H); ``friction`` the drive friction it knows (a
    :class:`~prr_dyn.model.friction.DriveFriction`, or None), fed forward by
    the controllers asked to (``friction_feedforward=True``,
    :func:`feedforward_friction`) and by nothing else: H, C, G and the
    regressors stay those of (2.7).

    Methods take actuated coordinates (as measured) and return numpy arrays
    that are *views reused by the next call of the same method*: use or copy
    them before calling it again.
    """

    def __init__(self, mech: Mechanism, armature: ArrayLike, pi: ArrayLike | None = None,
                 resources: Resources | None = None, friction: DriveFriction | None = None) -> None:
        from prr_dyn.symbolic.resources import resources as _resources  # CasADi: on first use
        if friction is not None and not (isinstance(friction, DriveFriction) and friction.n == mech.n):
            raise InputValueError(f"controller model friction must be a DriveFriction of {mech.n} "
                                  f"drives or None, got {friction!r}")
        self.friction = friction
        self.mech = mech
        self.n = mech.n
        self.res = resources or _resources(mech)
        c = self.res.compiled
        self._closure, self._hcg, self._task = c.closure, c.hcg, self.res.step.task
        self._ysl = c.Y_slotine_li
        self.armature = np.asarray(armature, float).copy()
        self._arm_diag = np.diag(self.armature)
        self.pi = self.res.funcs.pi.copy() if pi is None else np.asarray(pi, float).copy()
        self.custom_pi = pi is not None
        self._guess = mech.neutral.copy()
        self._model = self.res.step.model
        mi = self._model.inputs
        mi[4][:] = self.armature
        self._mi = mi
        self._mo = self._model.outputs
        self._mv = self._model.views

    # -- configuration ---------------------------------------------------
    def closure(self, q_a: np.ndarray) -> np.ndarray:
        """Full closed configuration q (nq,) at q_a, Newton warm-started from
        the previous call's solution."""
        q, _, ok = self._closure(q_a, self._guess)
        if ok[0] != 1.0:
            q, _, ok = self._closure(q_a, self.mech.neutral)
            if ok[0] != 1.0:
                raise ClosureError(f"{self.mech.name}: controller model: no closure at q_a = {q_a}")
        self._guess[:] = q
        return self._guess

    def reset(self, q_guess: np.ndarray | None = None) -> None:
        """Warm-start the next closure solve from ``q_guess`` (nq,), default neutral."""
        self._guess[:] = self.mech.neutral if q_guess is None else q_guess

    # -- dynamics ---------------------------------------------------------
    def hcg(self, q_a: np.ndarray, dq_a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(H + diag(armature), C, G) (2.7)-(2.9) at (q_a, q̇_a), the closure
        solved in the same compiled call. URDF π only; with a custom π use
        :meth:`inertia`, :meth:`coriolis_times`, :meth:`gravity`."""
        self._query(q_a, dq_a)
        v = self._mv
        return v[2], v[3], v[4]

    def _query(self, q_a: np.ndarray, dq_a: np.ndarray, ddq_a: np.ndarray | None = None) -> None:
        if self.custom_pi:
            raise InputValueError("hcg() and inverse_dynamics() use the URDF's π; with a custom "
                                  "π use inertia(), coriolis_times(), gravity()")
        mi = self._mi
        mi[0][:] = q_a
        mi[1][:] = dq_a
        if ddq_a is not None:
            mi[2][:] = ddq_a
        mi[3][:] = self._guess
        self._model.eval()
        mo = self._mo
        if mo[1][0] != 1.0:
            self.closure(q_a)              # falls back to a cold start, or raises
            mi[3][:] = self._guess
            self._model.eval()
        self._guess[:] = mo[0]

    def inverse_dynamics(self, q_a: np.ndarray, dq_a: np.ndarray, ddq_a: np.ndarray) -> np.ndarray:
        """τ = (H + diag(armature)) q̈_a + C q̇_a + G (2.7) at the configuration
        q_a (one compiled call with the closure)."""
        self._query(q_a, dq_a, ddq_a)
        return self._mo[5]

    def slotine_li(self, q_a: np.ndarray, dq_a: np.ndarray, u: np.ndarray, du: np.ndarray) -> np.ndarray:
        """Y (n × n_π) with Y π = H u̇ + C(q, q̇) u + G, (5.7), *without* the
        armature term diag(armature) u̇ (known, added by the caller)."""
        q = self.closure(q_a)
        return self._ysl(q, dq_a, u, du)

    def inertia(self, q_a: np.ndarray) -> np.ndarray:
        """H(q; π) + diag(armature) for this model's π."""
        n = self.n
        H = np.zeros((n, n))
        z = np.zeros(n)
        for i in range(n):
            e = np.zeros(n)
            e[i] = 1.0
            H[:, i] = self.slotine_li(q_a, z, z, e) @ self.pi - self.gravity(q_a)
        return H + self._arm_diag

    def coriolis_times(self, q_a: np.ndarray, dq_a: np.ndarray, u: np.ndarray) -> np.ndarray:
        """C(q, q̇) u for this model's π."""
        z = np.zeros(self.n)
        return self.slotine_li(q_a, dq_a, u, z) @ self.pi - self.gravity(q_a)

    def gravity(self, q_a: np.ndarray) -> np.ndarray:
        """G(q; π) for this model's π (N | N·m)."""
        z = np.zeros(self.n)
        return self.slotine_li(q_a, z, z, z) @ self.pi

    # -- kinematics ---------------------------------------------------------
    def task(self, q_a: np.ndarray, dq_a: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pose, J_x, J̇_x q̇_a) of the configuration q_a: forward kinematics."""
        q = self.closure(q_a)
        return self._task(q, np.zeros(self.n) if dq_a is None else dq_a)

    def jacobian_p(self, q_a: np.ndarray) -> np.ndarray:
        """J_p (4.7) = J_x⁻¹ at the measured configuration (a new array)."""
        _, Jx, _ = self.task(q_a)
        try:
            return np.linalg.inv(Jx)
        except np.linalg.LinAlgError:
            raise SingularConfiguration(f"{self.mech.name}: task Jacobian singular at q_a = {q_a}") from None


class ControlTask(Protocol):
    """What a controller may read of the experiment it runs: the controllers
    are below the simulation layer, so they know an experiment only by this
    view (:class:`prr_dyn.simulation.experiment.Experiment` is one).

    ``name`` (a cache key of the cs design), ``vertices`` (k × m, the task
    path's poses: the ρ of (6.11)), :meth:`parameter_set` and
    :meth:`initial_estimate` (the adaptive controllers' θ and θ̂(0))."""

    @property
    def name(self) -> str: ...

    @property
    def vertices(self) -> np.ndarray: ...

    def parameter_set(self, mech: Mechanism) -> Any:
        """The estimated parameters on ``mech`` (a
        :class:`~prr_dyn.identification.parameters.ParameterSet`), or None
        for the controller's default."""

    def initial_estimate(self, pset: Any) -> Any:
        """θ̂(0) of ``pset`` ((g,) array), or None for its nominal values."""


@dataclass
class ControllerContext:
    """What a controller factory gets: the mechanism, its :class:`ControllerModel`,
    the sample period ``dt`` (s), the drives' ``force_limit`` (n,), the
    experiment (a :class:`ControlTask`, e.g. for the ρ of (6.11) and its
    gains, or None), the reference (for design-time quantities), the
    encoders ``sensors`` (a :class:`~prr_dyn.model.encoders.SensorConfig`,
    None for the default one: the resolution δ (m | rad per count) of the
    gain rule, :mod:`prr_dyn.control.gain_rule`) and the name of the plant
    profile ``plant_profile`` the controller runs on (its tuned gains, if
    the experiment has some: :func:`prr_dyn.control.registry.layered_options`)."""
    mech: Mechanism
    model: ControllerModel
    dt: float
    force_limit: np.ndarray
    experiment: ControlTask | None = None
    reference: Reference | None = None
    options: dict = field(default_factory=dict)
    sensors: SensorConfig | None = None
    plant_profile: str = "ideal"

    @property
    def encoders(self) -> SensorConfig:
        """The encoders: :attr:`sensors`, else the simulator's default."""
        return self.sensors if self.sensors is not None else SensorConfig()

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return self.mech.n


class Controller:
    """Base class. Subclasses implement :meth:`compute`; :meth:`step` forms the
    velocity estimate first. ``name`` is the registry name.

    Parameters
    ----------
    context : ControllerContext
        Mechanism, controller model, sample period Δt (s), force limits
        (N | N·m), experiment, reference.
    velocity_cutoff_hz : float, optional
        Cut-off f_c (Hz) of the velocity estimators' low-pass
        (:class:`VelocityEstimator`); ``inf`` for the plain backward
        difference.

    Raises
    ------
    InputValueError
        A non-positive cut-off.
    """
    name = "base"
    #: where the gains came from: "experiment", "tuned", "rule", "design" or "set"
    #: (set by :func:`prr_dyn.control.registry.make`; None when built directly)
    gain_source: str | None = None
    #: {gain option: source} of the gains given, and "bandwidth": "rule" when computed
    gain_sources: dict | None = None
    #: a sentence on the choice of the gains for the reports, or None
    gain_note: str | None = None
    #: the gain rule's choice (:class:`~prr_dyn.control.gain_rule.RuleChoice`)
    #: when the controller computed its bandwidth, else None
    rule: Any = None

    def __init__(self, context: ControllerContext, *,
                 velocity_cutoff_hz: float = DEFAULT_VELOCITY_CUTOFF_HZ) -> None:
        self.context = context
        self.model = context.model
        self.n = context.n
        self.dt = float(context.dt)
        self.force_limit = np.asarray(context.force_limit, float)
        self.velocity = VelocityEstimator(self.dt, velocity_cutoff_hz)
        self.error_velocity = VelocityEstimator(self.dt, velocity_cutoff_hz)

    def reset(self, t0: float, y0: np.ndarray, ref0: ReferenceSample | None) -> None:
        """Start at time t0 with the first reading y0 and reference sample ref0."""
        self.velocity.reset(y0)
        self.error_velocity.reset(np.zeros(self.n) if ref0 is None else ref0.q - y0)
        self.model.reset(None if ref0 is None or getattr(self.context.reference, "q_full", None) is None
                         else self.context.reference.q_full[ref0.k])  # type: ignore[union-attr]  # getattr checked it
        self._reset(t0, np.asarray(y0, float), ref0)

    def _reset(self, t0: float, y0: np.ndarray, ref0: ReferenceSample | None) -> None:
        pass

    def tracking_error(self, y: np.ndarray, ref: ReferenceSample) -> tuple[np.ndarray, np.ndarray]:
        """(e, ė̂): e = q_d − y and its rate from differences of e (call once
        per sample; module docstring: why the error, not v̂ − q̇_d)."""
        e = ref.q - y
        return e, self.error_velocity.update(e)

    def step(self, t: float, y: np.ndarray, ref: ReferenceSample) -> np.ndarray:
        """τ_k (n,) from the reading y_k and the reference sample ref_k."""
        dy = self.velocity.update(y)
        return self.compute(t, y, dy, ref)

    def compute(self, t: float, y: np.ndarray, dy: np.ndarray, ref: ReferenceSample) -> np.ndarray:
        """τ_k (n,) (N | N·m) from the reading ``y``, its velocity estimate
        ``dy`` and the reference sample: what a subclass implements."""
        raise NotImplementedError

    def gains(self) -> dict:
        """The gains, as {name: list} in SI units (for reports)."""
        return {}

    def diagnostics(self) -> dict:
        """Anything to report after a run (e.g. θ̂ of an adaptive law)."""
        return {}


class ZeroController(Controller):
    """τ = 0 (open loop; energy and free-motion tests)."""
    name = "zero"

    def compute(self, t: float, y: np.ndarray, dy: np.ndarray, ref: ReferenceSample) -> np.ndarray:
        return np.zeros(self.n)
