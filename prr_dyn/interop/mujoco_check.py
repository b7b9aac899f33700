"""prr-dyn's simulator against MuJoCo on the exported MJCF.

:func:`compare_open_loop` drives both with the same open-loop actuator
forces τ(t), held over each sample period (zero-order hold, as prr-dyn's
controllers are), from the same initial configuration at rest, and reports
how far MuJoCo's soft equality constraints let it drift from prr-dyn's exact
closure. MuJoCo is imported here only (it is a test/optional dependency).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["OpenLoopComparison", "compare_open_loop", "mujoco_mass_matrix", "mujoco_model",
           "gravity_held_forces", "open_loop_run", "sine_forces"]


@dataclass(frozen=True)
class OpenLoopComparison:
    """Result of :func:`compare_open_loop` (lengths m, angles rad).

    max_joint_deviation : max over samples and actuated joints of
        |q_a(MuJoCo) − q_a(prr-dyn)|;
    max_passive_deviation : the same over the passive joints;
    max_loop_gap : max over samples of MuJoCo's equality-constraint violation
        (position rows, m for connect; m or rad for weld);
    max_travel : max |q_a(t) − q_a(0)| of prr-dyn's run (the scale of the motion);
    prr_closure_residual : prr-dyn's max closure residual (m).
    """
    max_joint_deviation: float
    max_passive_deviation: float
    max_loop_gap: float
    max_travel: float
    prr_closure_residual: float
    duration: float


def sine_forces(amplitude, frequency_hz, phase=0.0, offset=0.0):
    """τ_i(t) = offset_i + amplitude_i sin(2π f_i t + phase_i) (N | N·m), a
    function of t (s) → (n,)."""
    A, f, p, o = (np.atleast_1d(np.asarray(v, float)) for v in (amplitude, frequency_hz, phase, offset))
    return lambda t: o + A * np.sin(2 * np.pi * f * t + p)


def gravity_held_forces(mech, amplitude=5.0, frequency_hz=None):
    """τ(t) = G(q₀) + A_i cos(2π f_i t) (N | N·m): the drives hold gravity at
    the assembled reference q₀ (:attr:`~prr_dyn.model.mechanism.Mechanism.neutral`)
    plus cosines of alternating sign, the input of the Gough-Stewart
    comparison.

    Parameters
    ----------
    mech : Mechanism
    amplitude : float
        |A_i| (N | N·m); A_i = +amplitude for even i, −amplitude for odd i.
    frequency_hz : array_like, optional
        f_i (Hz), default 1.5 + 0.2 i.

    Returns
    -------
    callable
        t (s) → τ (n,), :func:`sine_forces`.
    """
    G0 = mech.state(mech.neutral[mech.idx_qa], backend="pinocchio").G
    f = 1.5 + 0.2 * np.arange(mech.n) if frequency_hz is None else frequency_hz
    amp = amplitude * np.where(np.arange(mech.n) % 2 == 0, 1.0, -1.0)
    return sine_forces(amp, f, np.pi / 2, G0)


def _mj():
    try:
        import mujoco
    except ImportError:
        raise InputValueError("MuJoCo is not installed: pip install 'mujoco>=3.2.4'") from None
    return mujoco


def mujoco_mass_matrix(mech, q=None, **mjcf_options) -> np.ndarray:
    """MuJoCo's joint-space mass matrix (nv × nv, kg | kg·m² …) of the
    exported MJCF at ``q`` (Pinocchio configuration, default the assembled
    reference), with the armature removed from its diagonal."""
    from prr_dyn.interop.mjcf import qpos_from_q, to_mjcf
    mujoco = _mj()
    m = mujoco.MjModel.from_xml_string(to_mjcf(mech, **mjcf_options))
    d = mujoco.MjData(m)
    d.qpos[:] = qpos_from_q(mech, mech.neutral if q is None else q)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M - np.diag(m.dof_armature)


def open_loop_run(mech, forces, duration: float = 1.0, *, q_a0=None, q_guess=None,
                  dt: float = 1e-3):
    """prr-dyn's closed-chain plant driven open loop.

    Parameters
    ----------
    mech : Mechanism
    forces : callable
        t (s) → τ (n,) (N | N·m), held over each period ``dt``.
    duration : float
        Simulated time (s), > 0.
    q_a0, q_guess : array_like, optional
        Start at rest at ``q_a0`` (default the assembled reference);
        ``q_guess`` picks the assembly branch.
    dt : float
        Sample period (s).

    Returns
    -------
    sim : Simulator
        The :class:`~prr_dyn.simulation.simulator.Simulator` (drives from the
        URDF, exact encoders, no force limit).
    run : SimulationResult
        Its run of ``round(duration / dt)`` samples.

    Raises
    ------
    InputValueError
        ``duration`` not > 0.
    """
    from prr_dyn.control.base import Controller, ControllerContext, ControllerModel
    from prr_dyn.simulation.simulator import PlantConfig, SensorConfig, Simulator
    if not (np.isfinite(duration) and duration > 0):
        raise InputValueError(f"duration must be > 0 s, got {duration!r}")
    steps = int(round(duration / dt))
    plant = PlantConfig.default(mech, force_limit=np.inf)
    sim = Simulator(mech, plant, SensorConfig.exact(), dt=dt)

    class OpenLoop(Controller):
        name = "open_loop"

        def compute(self, t, y, dy, ref):
            return np.asarray(forces(t), float)

    ctx = ControllerContext(mech, ControllerModel(mech, plant.armature, resources=sim.res), dt,
                            plant.force_limit)
    return sim, sim.run(OpenLoop(ctx), steps=steps, q0=q_a0, q_guess=q_guess, progress=False)


def mujoco_model(mech, q, **mjcf_options):
    """MuJoCo's model and data of :func:`~prr_dyn.interop.mjcf.to_mjcf`
    (exported without joint limits, which prr-dyn does not model), at rest
    at the Pinocchio configuration ``q``.

    Parameters
    ----------
    mech : Mechanism
    q : array_like
        Configuration (nq,), assembled.
    **mjcf_options
        Options of :func:`~prr_dyn.interop.mjcf.to_mjcf` (``timestep``
        default :data:`~prr_dyn.interop.mjcf.DEFAULT_TIMESTEP` s,
        ``solref``, ``solimp``).

    Returns
    -------
    model : mujoco.MjModel
    data : mujoco.MjData
        After ``mj_forward`` at ``q``.

    Raises
    ------
    InputValueError
        MuJoCo is not installed, or an option :func:`~prr_dyn.interop.mjcf.to_mjcf` refuses.
    """
    from prr_dyn.interop.mjcf import DEFAULT_TIMESTEP, qpos_from_q, to_mjcf
    mujoco = _mj()
    options = {"timestep": DEFAULT_TIMESTEP, **mjcf_options, "joint_limits": False}
    m = mujoco.MjModel.from_xml_string(to_mjcf(mech, **options))
    d = mujoco.MjData(m)
    d.qpos[:] = qpos_from_q(mech, q)
    mujoco.mj_forward(m, d)
    return m, d


def compare_open_loop(mech, forces, duration: float = 1.0, *, q_a0=None, q_guess=None,
                      dt: float = 1e-3, **mjcf_options) -> OpenLoopComparison:
    """Run prr-dyn's :class:`~prr_dyn.simulation.simulator.Simulator` (drives
    from the URDF, exact encoders, no force limit; :func:`open_loop_run`) and
    MuJoCo on :func:`~prr_dyn.interop.mjcf.to_mjcf` (:func:`mujoco_model`)
    under ``forces(t)`` (N | N·m, held over each period ``dt``) for
    ``duration`` s from rest at ``q_a0`` (default the assembled reference;
    ``q_guess`` picks the assembly branch)."""
    mujoco = _mj()
    sim, run = open_loop_run(mech, forces, duration, q_a0=q_a0, q_guess=q_guess, dt=dt)
    steps = len(run.q_full) - 1
    m, d = mujoco_model(mech, run.q_full[0], **mjcf_options)
    sub = int(round(dt / m.opt.timestep))
    if abs(sub * m.opt.timestep - dt) > 1e-12 * dt:
        raise InputValueError(f"the MJCF timestep {m.opt.timestep} s must divide dt = {dt} s")
    # MuJoCo dof index of each Pinocchio velocity coordinate (same joint order)
    qpos_of_v = _qpos_index_of_v(mech)
    dev_a = dev_p = gap = 0.0
    idx_a, idx_p = mech.idx_a, mech.idx_p
    for k in range(steps):
        d.ctrl[:] = run.tau[k]
        for _ in range(sub):
            mujoco.mj_step(m, d)
        q_mj = d.qpos[qpos_of_v]
        q_pd = run.q_full[k + 1]
        dev_a = max(dev_a, float(np.abs(q_mj[idx_a] - q_pd[idx_a]).max()))
        if idx_p.size and qpos_of_v.size == mech.model.nv:
            dev_p = max(dev_p, float(np.abs(_wrap(q_mj[idx_p] - q_pd[idx_p], mech.revolute_v[idx_p])).max()))
        eq_rows = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
        if np.any(eq_rows):
            gap = max(gap, float(np.abs(d.efc_pos[eq_rows]).max()))
    travel = float(np.abs(run.q - run.q[0]).max())
    return OpenLoopComparison(dev_a, dev_p, gap, travel, float(run.closure_residual.max()), duration)


def _wrap(x, revolute):
    return np.where(revolute, (x + np.pi) % (2 * np.pi) - np.pi, x)


def _qpos_index_of_v(mech) -> np.ndarray:
    """qpos index of each velocity coordinate for 1-DoF joints (empty if the
    model has multi-DoF joints, whose coordinates do not compare one to one)."""
    model = mech.model
    if model.nq != model.nv:
        return np.array([], int)
    return np.arange(model.nv)
