"""Closed-chain simulator with a discrete-time controller (docs/architecture.md, "Simulation and control").

The plant is integrated **in actuated coordinates** (q_a, q̇_a) and the loop
closure is solved at every Runge-Kutta stage and at the end of every step
(:mod:`prr_dyn.symbolic.step`), so the loop never drifts: the logged
closure residual max |Φ(q)| and velocity-constraint residual max |K T q̇_a|
stay at round-off. One plant step — RK4 substeps, closure solves, residuals —
is **one call of a compiled CasADi function**.

The controller is discrete-time: at t_k = k Δt (default Δt = 1 ms, the
thesis's 1 kHz) it receives only the encoder reading

    y_k = δ · round((q_a(t_k) + n_k) / δ)

(quantization δ, seeded Gaussian noise n_k) and the reference sample k, and
returns τ_k, which the drive holds (zero-order hold) over [t_k, t_{k+1})
after clipping to the force limits — or, with a one-sample computation
delay (``PlantConfig.delay = 1``), over [t_{k+1}, t_{k+2}), the drive
holding 0 over the first interval [t_0, t_1) (docs/plant.md); a drive with
a current-loop lag (``PlantConfig.drive_lag``) applies the lag's mean over
each interval (:mod:`prr_dyn.model.drive_lag`). Velocities are the controller's own
business (differences of y, :class:`prr_dyn.control.base.VelocityEstimator`);
it never sees q̇_a, q̈_a or the plant's parameters.

The plant (:class:`~prr_dyn.simulation.config.PlantConfig`) is the URDF model plus, per actuated joint,
the reflected motor inertia (armature) and the friction of the drive
(:class:`~prr_dyn.model.friction.DriveFriction`: viscous, Coulomb,
Stribeck) its ``<transmission>``, ``<dynamics>`` and ``<friction>``
declare (:mod:`prr_dyn.model.drives`; the P-R-R's, from the thesis's
Table 4.1: docs/departures.md, "Numbers taken from the thesis"),
the force limits of its ``<limit effort>``, optionally a different π (a
payload), the computation delay and the drive lag. Named plants (``ideal``, ``lab``) are
in :mod:`prr_dyn.simulation.plants`. The controllers' model
(:class:`prr_dyn.control.base.ControllerModel`) has the armature, which is a
datasheet value, but neither the friction nor the payload nor the delay and lag nor
the plant's geometric calibration errors (``PlantConfig.geometry``,
docs/calibration-errors.md).

SI units: m, rad, s, kg, N (N m for revolute joints).
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from prr_dyn.errors import ClosureError, InputValueError
from prr_dyn.model.drive_lag import lag_coefficients, lag_step
from prr_dyn.model.geometry import as_geometry
from prr_dyn.model.state import as_vector
from prr_dyn.progress import bar as progress_bar
from prr_dyn.symbolic.resources import Resources, resources
from prr_dyn.symbolic.step import friction_vector

from .config import (  # noqa: F401
    ENCODER_COUNTS,
    SCREW_LEAD,
    PlantConfig,
    SensorConfig,
    drive_armature,
    drive_damping,
    urdf_force_limit,
)

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from prr_dyn.control.base import Controller
    from prr_dyn.model.mechanism import Mechanism
    from prr_dyn.reference.trajectory import Reference

__all__ = ["PlantConfig", "SensorConfig", "Simulator", "SimResult", "Resources", "resources",
           "SCREW_LEAD", "ENCODER_COUNTS", "drive_armature", "drive_damping", "urdf_force_limit"]

# --------------------------------------------------------------------------
# result
# --------------------------------------------------------------------------

@dataclass
class SimResult:
    """Logged signals at the samples t_k (N,): true q_a, q̇_a (N, n), full
    closed q (N, nq), encoder reading y (N, n), commanded τ (N, n; computed
    from y_k) and applied τ (N, n; the force the drive holds over
    [t_k, t_{k+1}): the clipped commanded τ_k, with a one-sample delay
    τ_{k−1} and 0 at k = 0, through the drive lag if any (its mean over the
    interval); the last one is not applied),
    per-step closure residual and velocity-constraint residual (N,),
    task pose (N, m) of the true configuration; wall time (s)."""
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_full: np.ndarray
    y: np.ndarray
    tau_cmd: np.ndarray
    tau: np.ndarray
    closure_residual: np.ndarray
    velocity_residual: np.ndarray
    pose: np.ndarray
    wall_s: float
    dt: float
    controller: str = ""
    diagnostics: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def real_time_factor(self) -> float:
        return self.duration / self.wall_s if self.wall_s > 0 else float("inf")


class Simulator:
    """Simulate a mechanism under a discrete-time controller.

    ``Simulator(mech, plant=None, sensors=None, dt=1e-3, substeps=None)``;
    :meth:`run` takes a controller (:class:`prr_dyn.control.base.Controller`)
    and a :class:`prr_dyn.reference.trajectory.Reference` sampled at ``dt``.

    Parameters
    ----------
    mech : Mechanism
        The mechanism (:func:`prr_dyn.load`).
    plant : PlantConfig, optional
        The plant: inertial parameters π, armature, drive friction, force
        limits (N | N·m), delay, drive lag, calibration errors; default
        :meth:`PlantConfig.default` (the URDF model and its drives).
    sensors : SensorConfig, optional
        Encoder quantization δ (m | rad), noise standard deviation and
        seed; default :class:`SensorConfig()`.
    dt : float, optional
        Control period Δt (s), the sample time of the reference; default
        1e-3 (1 kHz).
    substeps : int, optional
        RK4 substeps per control period; default
        :data:`prr_dyn.symbolic.step.DEFAULT_SUBSTEPS`.

    Raises
    ------
    InputValueError
        ``dt`` is not a positive number, or the plant's π has the wrong
        length (10 per body).
    """

    def __init__(self, mech: Mechanism, plant: PlantConfig | None = None, sensors: SensorConfig | None = None,
                 dt: float = 1e-3, substeps: int | None = None) -> None:
        if not (np.isfinite(dt) and dt > 0):
            raise InputValueError(f"dt must be > 0 s, got {dt!r}")
        self.mech = mech
        self.plant = plant or PlantConfig.default(mech)
        if self.plant.pi.shape != (10 * (mech.model.njoints - 1),):
            raise InputValueError(f"plant pi must have {10 * (mech.model.njoints - 1)} entries")
        self.sensors = sensors or SensorConfig()
        self.dt = float(dt)
        #: the plant's calibration errors γ, checked (zeros: nominal geometry)
        self.geometry = as_geometry(mech, self.plant.geometry)
        self.res = resources(mech, substeps)

    def run(self, controller: Controller, reference: Reference | None = None, *, steps: int | None = None,
            q0: ArrayLike | None = None, dq0: ArrayLike | None = None,
            q_guess: ArrayLike | None = None, progress: bool = True, label: str = "", compiled: bool | None = None
            ) -> SimResult:
        """Run from (q0, dq0) (default: the reference's first sample, at rest)
        for ``len(reference)`` samples (or ``steps`` + 1 without a reference).
        The initial closure is warm-started from ``q_guess`` (full q; default
        the reference's first sample or the neutral configuration), which
        selects the assembly branch far from neutral.
        ``controller.reset`` is called with the first measurement.
        A built-in controller (:mod:`prr_dyn.control.laws`) with a reference
        runs as one compiled loop (:mod:`prr_dyn.simulation.loop`: same
        samples, same encoder readings, the Python controller's state
        updated at the end); any other controller, or ``compiled=False``,
        through the Python loop below; so does a built-in controller whose
        law cannot follow it exactly (nq ≠ nv, or an A-S projection that is
        not a clip: :func:`prr_dyn.control.laws.unsupported`). ``compiled=True`` requires the
        compiled loop (:class:`InputValueError` if the controller has no law).
        ``progress``: progress on stderr for the Python loop
        (:func:`prr_dyn.progress.bar`: after 1 s of wall time; a bar on a
        terminal, plain lines elsewhere; a compiled run is a few calls of
        ≤ 100 samples and shows none).

        Parameters
        ----------
        controller : Controller
            A discrete-time controller (``step(t, y, ref) -> τ``), e.g.
            from :func:`prr_dyn.control.registry.make`.
        reference : Reference, optional
            Joint-space reference sampled at the simulator's ``dt``.
        steps : int, optional
            Number of steps without a reference (N = steps + 1 samples).
        q0, dq0 : array_like, shape (n,), optional
            Initial actuated position (m | rad) and velocity (m/s | rad/s).
        q_guess : array_like, shape (nq,), optional
            Warm start of the initial closure solve.
        progress : bool, optional
            Progress on stderr (Python loop only).
        label : str, optional
            Label of the progress bar; default the controller's name.
        compiled : bool, optional
            None: the compiled loop when the controller has a law; True:
            require it; False: the Python loop.

        Returns
        -------
        SimResult
            Logged signals at the samples t_k (s): q_a, q̇_a, q, encoder
            readings, commanded and applied τ (N | N·m), closure residuals,
            task poses (m, rad).

        Raises
        ------
        InputValueError
            A reference sampled at another ``dt``, neither a reference nor
            ``steps`` ≥ 1, a wrong shape or non-finite start, or
            ``compiled=True`` for a controller without a compiled law.
        ClosureError
            The loop does not close at the start or during a step.
        """
        start = self.start(reference, steps=steps, q0=q0, dq0=dq0, q_guess=q_guess)
        if compiled is not False:
            from prr_dyn.simulation import loop
            law = loop.law_of(controller) if reference is not None else None
            if law is None and compiled:
                raise InputValueError(f"controller {getattr(controller, 'name', controller)!r} "
                                      f"has no compiled law: {loop.why_not(controller, reference)}")
            if law is not None:
                return loop.run(self, controller, law, reference, start)
        return self._run_python(controller, reference, start, progress, label)

    def start(self, reference: Reference | None = None, *, steps: int | None = None, q0: ArrayLike | None = None,
              dq0: ArrayLike | None = None, q_guess: ArrayLike | None = None,
              geometry: ArrayLike | None = None) -> dict:
        """The run's start: N samples, initial q_a, q̇_a, q closed for the plant's
        geometry (``geometry``: γ of another plant, default the simulator's), noise (N, n)."""
        mech, n, dt = self.mech, self.mech.n, self.dt
        if reference is not None:
            if reference.t.size > 1 and abs(reference.dt - dt) > 1e-12 * dt:
                raise InputValueError(f"reference sampled at {reference.dt} s, simulator at {dt} s")
            N = len(reference)
        else:
            if steps is None or steps < 1:
                raise InputValueError("run() needs a reference or steps >= 1")
            N = int(steps) + 1
        q_a = (reference.q[0].copy() if reference is not None else mech.neutral[mech.idx_qa].copy()) \
            if q0 is None else as_vector(q0, n, "q0").copy()
        v_a = np.zeros(n) if dq0 is None else as_vector(dq0, n, "dq0").copy()
        guess = reference.q_full[0] if reference is not None else mech.neutral
        if q_guess is not None:
            guess = as_vector(q_guess, mech.model.nq, "q_guess")
        gamma = self.geometry if geometry is None else as_geometry(mech, geometry)
        full, _, ok = self.res.step.plant_closure(q_a, guess, gamma)
        if not ok[0]:
            raise ClosureError(f"{mech.name}: the loop does not close at the initial q_a = {q_a}")
        return {"N": N, "q_a": q_a, "v_a": v_a, "full": np.array(full, float),
                "noise": self.noise(N), "geometry": gamma}

    def noise(self, N: int, seed: int | None = None) -> np.ndarray:
        """(N, n) encoder noise of a run: ``default_rng(seed)`` (default the sensors' seed)."""
        rng = np.random.default_rng(self.sensors.seed if seed is None else seed)
        n = self.mech.n
        return rng.normal(size=(N, n)) * self.sensors.noise_std if self.sensors.noise_std > 0 \
            else np.zeros((N, n))

    def first_reading(self, q_a: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """The encoder reading y_0 = δ·round((q_a + n_0)/δ) of the first sample
        (the later ones come out of the compiled step)."""
        d = self.sensors.resolution
        y = q_a + noise
        return d * np.round(y / d) if d > 0 else y

    def _run_python(self, controller: Controller, reference: Reference | None, start: dict, progress: bool,
                    label: str) -> SimResult:
        mech, n, dt = self.mech, self.mech.n, self.dt
        N, q_a, v_a, full, noise = (start[k] for k in ("N", "q_a", "v_a", "full", "noise"))
        step = self.res.step_for(start["geometry"]).step
        si, so = step.inputs, step.outputs
        si[4][:] = self.plant.pi
        si[5][:] = self.plant.armature
        si[6][:] = friction_vector(self.plant.friction)
        si[7][:] = dt
        d = self.sensors.resolution
        si[9][:] = d
        si[len(si) - 1][:] = start["geometry"]
        lim = self.plant.force_limit
        nlim = -lim

        t = np.arange(N) * dt
        Q, DQ, Y = np.zeros((N, n)), np.zeros((N, n)), np.zeros((N, n))
        QF = np.zeros((N, mech.model.nq))
        TC, TA = np.zeros((N, n)), np.zeros((N, n))
        RES, VRES = np.zeros(N), np.zeros(N)
        si[0][:], si[1][:], si[2][:] = q_a, v_a, full
        Q[0], DQ[0], QF[0] = q_a, v_a, full
        if reference is not None:
            rs = reference.sample(0)
            at: Callable[[int], Any] = rs.at
        else:
            at = lambda k: None  # noqa: E731
        bar = progress_bar(N - 1, label or getattr(controller, "name", "run"), enabled=progress,
                           delay=1.0, unit="sample")
        every = max(N // 200, 1)
        o_q, o_v, o_full, o_res, o_vres, o_ok, o_y = so
        i_q, i_v, i_full, i_tau, i_noise = si[0], si[1], si[2], si[3], si[8]
        ctrl_step = controller.step
        maximum, minimum = np.maximum, np.minimum

        wall0 = time.perf_counter()
        y = self.first_reading(Q[0], noise[0])
        controller.reset(t[0], y, at(0))
        last = N - 1
        delayed = self.plant.delay == 1
        held = np.zeros(n)              # with a delay: the force of the previous sample
        lag = np.zeros(n)               # the drive lag's output at the sample instant
        lag_a, lag_b = lag_coefficients(self.plant.drive_lag, dt)
        for k in range(N):
            Y[k] = y
            tau = ctrl_step(t[k], y, at(k))
            TC[k] = tau
            tau = minimum(maximum(tau, nlim), lim)
            if delayed:
                tau, held = held, tau
            tau, lag = lag_step(tau, lag, lag_a, lag_b)
            TA[k] = tau
            if k == last:
                break
            i_tau[:] = tau
            i_noise[:] = noise[k + 1]
            step.eval()
            if o_ok[0] != 1.0:
                bar.close()
                raise ClosureError(f"{mech.name}: the closure did not converge during the step at "
                                   f"t = {t[k]:.4f} s (q_a = {o_q}): the motion left the "
                                   "workspace or met a singularity")
            i_q[:] = o_q
            i_v[:] = o_v
            i_full[:] = o_full
            k1 = k + 1
            Q[k1] = o_q
            DQ[k1] = o_v
            QF[k1] = o_full
            RES[k1] = o_res[0]
            VRES[k1] = o_vres[0]
            y = o_y.copy()
            if k % every == 0:
                bar.update(k - bar.n)
        wall = time.perf_counter() - wall0
        bar.close()
        return self.result(controller, t, Q, DQ, QF, Y, TC, TA, RES, VRES, wall)

    def result(self, controller: Controller, t: np.ndarray, Q: np.ndarray, DQ: np.ndarray, QF: np.ndarray,
               Y: np.ndarray, TC: np.ndarray, TA: np.ndarray, RES: np.ndarray, VRES: np.ndarray, wall: float,
               pose: np.ndarray | None = None, geometry: np.ndarray | None = None) -> SimResult:
        """The :class:`SimResult` of logged arrays (the initial closure residual
        and, unless given, the task poses computed here, for the plant's
        geometry: ``geometry`` (γ) of another plant, default the simulator's)."""
        gamma = self.geometry if geometry is None else geometry
        RES[0] = float(self.res.step.plant_phi(QF[0], gamma)[0])
        pose = self.poses(QF, gamma) if pose is None else pose
        finish = getattr(controller, "finish", None)
        if finish is not None:          # a built-in controller: its law's state and logs into its reports
            finish()
        diag = controller.diagnostics() if hasattr(controller, "diagnostics") else {}
        return SimResult(t, Q, DQ, QF, Y, TC, TA, RES, VRES, pose, wall, self.dt,
                         getattr(controller, "name", type(controller).__name__), diag)

    def poses(self, q_full: np.ndarray, geometry: ArrayLike | None = None) -> np.ndarray:
        """Task poses of closed configurations (N, nq) → (N, m) for the plant's
        true geometry (``geometry``: γ, default the simulator's): one mapped call."""
        N = q_full.shape[0]
        m = len(self.mech.task_coordinates)
        if N == 0:
            return np.zeros((0, m))
        maps = self.__dict__.setdefault("_pose_maps", {})
        if N not in maps:
            maps[N] = self.res.step.functions["plant_pose"].map(N)
        gamma = self.geometry if geometry is None else as_geometry(self.mech, geometry)
        pose = maps[N](np.asarray(q_full, float).T, gamma)
        return np.array(pose).reshape(m, N).T
