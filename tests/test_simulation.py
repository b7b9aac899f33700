"""Simulator: energy, closure residuals, integrator order, sensors."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from prr_dyn.control.base import ControllerContext, ControllerModel, ZeroController
from prr_dyn.errors import InputValueError
from prr_dyn.model import state
from prr_dyn.model.friction import DriveFriction
from prr_dyn.simulation import simulator as simulation
from prr_dyn.symbolic.step import friction_vector


def _ctx(mech, sim, dt=1e-3):
    return ControllerContext(mech, ControllerModel(mech, sim.plant.armature, resources=sim.res),
                             dt, sim.plant.force_limit)


def _energy(mech, r, k, arm, tau0=None):
    s = mech.state(r.q[k], r.dq[k], r.q_full[k])
    d = mech.model.createData()
    E = pin.computeKineticEnergy(mech.model, d, s.q, s.v) + 0.5 * np.sum(arm * r.dq[k] ** 2) \
        + pin.computePotentialEnergy(mech.model, d, s.q)
    return E - (0.0 if tau0 is None else tau0 @ r.q[k])


def test_plant_fd_matches_pinocchio(prr):
    """plant_fd with zero armature/damping is H⁻¹(τ − Cq̇ − G) of the model
    core; 1e-10 relative: both are exact solves of the same 3×3 system, so
    only round-off (~1e-15 × cond(H) ~ 1e2) separates them."""
    sim = simulation.Simulator(prr)
    s = prr.state([0.01, -0.005, 0.008], [0.1, -0.05, 0.02])
    tau = np.array([20.0, -5.0, 7.0])
    ref = state.forward_dynamics(s, tau)
    got = sim.res.step.plant_fd(s.q, s.v_a, tau, sim.plant.pi, np.zeros(3),
                                friction_vector(DriveFriction.none(3)), sim.geometry)
    assert np.allclose(got, ref, rtol=1e-10, atol=1e-12)


def test_prr_energy_conserved_over_2s(prr):
    """τ = 0, no damping: E = T + ½ J_m q̇² + U conserved to ≤ 1e-6 relative
    over 2 s (a required bound; RK4 at 1 ms on this slow motion is
    ~1e-14). Started at a few mm/s so that the platform stays in the
    workspace (≤ 10 mm of travel in 2 s)."""
    plant = simulation.PlantConfig.default(prr, damping=0.0, force_limit=np.inf)
    sim = simulation.Simulator(prr, plant, simulation.SensorConfig.exact())
    r = sim.run(ZeroController(_ctx(prr, sim)), steps=2000, dq0=[0.004, -0.002, 0.003])
    E = np.array([_energy(prr, r, k, plant.armature) for k in range(0, 2001, 100)])
    assert np.abs(E - E[0]).max() <= 1e-6 * abs(E[0])
    assert r.closure_residual.max() <= 1e-10 and r.velocity_residual.max() <= 1e-10


#: Power balance of a damped free motion, relative to the energy dissipated:
#: RK4's global error and composite Simpson's quadrature error are both
#: O((h/T)⁴); at h = 1 ms with the motion's time scale T = (H + J_m)/B ≈
#: 20 kg / 8.3 N·s/m ≈ 2.4 s that is ~1e-13, above the round-off of E
#: (~1e-16 of E(0)); measured 3.8e-15. Bound 1e-10: a damping coefficient
#: wrong by one part in 1e9 would show.
POWER_BALANCE_RTOL = 1e-10


def test_prr_energy_drop_is_the_damping_dissipation(prr):
    """τ = 0 with the drives' viscous damping B (≈ 8.3 N·s/m per joint):
    E(0) − E(t) = ∫₀ᵗ q̇ᵀ B q̇ dt at every other sample (power balance Ė = −q̇ᵀBq̇),
    E from Pinocchio's kinetic and potential energy plus ½ q̇ᵀ J_m q̇, the
    integral by composite Simpson over the samples. Started at 2 cm/s, 0.5 s
    (≤ 10 mm of travel): the damping removes about a third of the kinetic
    energy, so an unsigned or missing damping term cannot pass."""
    from scipy.integrate import simpson
    plant = simulation.PlantConfig.default(prr, force_limit=np.inf)
    B = plant.damping
    assert np.all(B > 8.0)
    sim = simulation.Simulator(prr, plant, simulation.SensorConfig.exact())
    r = sim.run(ZeroController(_ctx(prr, sim)), steps=500, dq0=[0.02, -0.015, 0.01])
    E = np.array([_energy(prr, r, k, plant.armature) for k in range(501)])
    power = np.einsum("ki,i,ki->k", r.dq, B, r.dq)                       # W
    ks = np.arange(2, 501, 2)                                           # even: Simpson panels
    dissipated = np.array([simpson(power[:k + 1], x=r.t[:k + 1]) for k in ks])
    drop = E[0] - E[ks]
    s0 = prr.state(r.q[0], r.dq[0], r.q_full[0])
    kinetic0 = pin.computeKineticEnergy(prr.model, prr.model.createData(), s0.q, s0.v) \
        + 0.5 * np.sum(plant.armature * r.dq[0] ** 2)
    worst = np.abs(drop - dissipated).max() / dissipated[-1]
    print(f"dissipated {dissipated[-1]:.4g} J of T(0) = {kinetic0:.4g} J; power-balance error "
          f"{worst:.3g} relative")
    assert dissipated[-1] > 0.2 * kinetic0            # the damping did work: not vacuous
    assert worst <= POWER_BALANCE_RTOL, worst


def test_five_bar_energy_with_gravity(five_bar, five_bar_hanging):
    """Vertical five-bar, gravity in the plane, τ = 0, no damping: kinetic
    plus potential energy conserved to ≤ 1e-6 relative over 2 s. Released
    0.15 rad from its hanging (stable) equilibrium, it swings for 2 s
    without reaching a singular configuration (from the upright neutral,
    an unstable equilibrium, it would fall into a stretched one within
    0.2 s). Relative to the energy exchanged between T and U, so that the
    bound is not met by a large constant offset of U."""
    q_eq, q_full = five_bar_hanging
    s_eq = five_bar.state(q_eq, q_guess=q_full)
    assert np.linalg.eigvalsh(np.column_stack([(five_bar.state(q_eq + 1e-6 * e, q_guess=q_full).G
                                                - five_bar.state(q_eq - 1e-6 * e, q_guess=q_full).G) / 2e-6
                                               for e in np.eye(2)]))[0] > 0   # a minimum of U: stable
    plant = simulation.PlantConfig.default(five_bar, damping=0.0, force_limit=np.inf)
    sim = simulation.Simulator(five_bar, plant, simulation.SensorConfig.exact())
    r = sim.run(ZeroController(_ctx(five_bar, sim)), steps=2000, q0=q_eq + np.array([0.15, 0.0]),
                q_guess=s_eq.q)
    E = np.array([_energy(five_bar, r, k, plant.armature) for k in range(0, 2001, 50)])
    d = five_bar.model.createData()
    U = np.array([pin.computePotentialEnergy(five_bar.model, d, r.q_full[k]) for k in range(0, 2001, 50)])
    exchanged = np.ptp(U)
    assert exchanged > 1e-3                      # it did swing: the test is not vacuous (J)
    assert np.abs(E - E[0]).max() <= 1e-6 * exchanged
    assert r.closure_residual.max() <= 1e-10 and r.velocity_residual.max() <= 1e-10


def test_integrator_fourth_order(prr):
    """Constant τ from a moving start, final state at 0.12 s for h = 4, 2,
    1, 0.5 ms against h = 0.125 ms: the observed order log2(e_h / e_h/2)
    lies in [3.5, 4.6] (RK4: 4; the band allows the pre-asymptotic first
    halving and the reference's own error, 2⁻¹² of e_0.5ms)."""
    class Const(ZeroController):
        def compute(self, t, y, dy, ref):
            return np.array([150.0, -80.0, 60.0])
    plant = simulation.PlantConfig.default(prr, force_limit=np.inf)
    finals = {}
    for h in (4e-3, 2e-3, 1e-3, 5e-4, 1.25e-4):
        sim = simulation.Simulator(prr, plant, simulation.SensorConfig.exact(), dt=h)
        r = sim.run(Const(_ctx(prr, sim, h)), steps=int(round(0.12 / h)), dq0=[0.05, 0.0, -0.05])
        finals[h] = np.concatenate([r.q[-1], r.dq[-1]])
    errs = np.array([np.abs(finals[h] - finals[1.25e-4]).max() for h in (4e-3, 2e-3, 1e-3, 5e-4)])
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all((orders > 3.5) & (orders < 4.6)), orders


def test_sensors_quantize_and_are_seeded(prr):
    """Readings are integer multiples of δ (to 1e-9 δ: float round-off of
    δ·k); the same seed gives the same readings, another seed other ones."""
    logs = {}
    for seed in (0, 0, 1):
        sens = simulation.SensorConfig(seed=seed)
        sim = simulation.Simulator(prr, sensors=sens)
        r = sim.run(ZeroController(_ctx(prr, sim)), steps=50, dq0=[0.01, 0.0, 0.0])
        d = sens.resolution
        assert np.abs(r.y / d - np.round(r.y / d)).max() < 1e-9
        logs.setdefault(seed, []).append(r.y)
    assert np.array_equal(logs[0][0], logs[0][1])
    assert not np.array_equal(logs[0][0], logs[1][0])


def test_force_limits_clip(prr):
    class Big(ZeroController):
        def compute(self, t, y, dy, ref):
            return np.array([1e5, -1e5, 10.0])
    sim = simulation.Simulator(prr)
    r = sim.run(Big(_ctx(prr, sim)), steps=3)
    lim = sim.plant.force_limit
    assert np.allclose(r.tau[:, 0], lim[0]) and np.allclose(r.tau[:, 1], -lim[1])
    assert np.allclose(r.tau[:, 2], 10.0) and r.tau_cmd[0, 0] == 1e5


def test_drive_constants(prr, five_bar):
    """Reflected drive values of docs/departures.md ("Numbers taken from the thesis"), read from the P-R-R's
    transmissions: ≈ 14.3 kg and ≈ 8.3 N s/m (3 digits, hence 0.05); the five-bar declares no drive."""
    assert np.all(np.abs(simulation.drive_armature(prr) - 14.3) < 0.05)
    assert np.all(np.abs(simulation.drive_damping(prr) - 8.3) < 0.05)
    assert not five_bar.drive_armature.any() and not five_bar.drive_damping.any()


def test_bad_configuration(prr):
    with pytest.raises(InputValueError):
        simulation.Simulator(prr, dt=0.0)
    with pytest.raises(InputValueError):
        simulation.SensorConfig(resolution=-1.0)
    with pytest.raises(InputValueError):
        simulation.PlantConfig.default(prr, damping=[1.0, 2.0])


def test_step_flags_an_unclosed_stage(prr):
    """The RK4 inner stages close by one Newton step from a second-order
    prediction (prr_dyn.symbolic.step._rk4_substep). At h = 1 ms and 0.3 m/s
    the step converges; at h = 40 ms the stages' q_a move 6 mm, the one step
    leaves max |Φ| above STAGE_TOLERANCE (error ~ (6 mm)⁶·curvature⁵)
    while the end's convergent solve still closes the loop: ``converged``
    must be 0 (the simulator then raises ClosureError), not a silently
    wrong stage."""
    from prr_dyn.model.closure import CLOSURE_TOLERANCE
    sim = simulation.Simulator(prr)
    step = sim.res.step.step
    s = prr.state(prr.neutral[prr.idx_qa], [0.3, -0.2, 0.25])
    p = sim.plant
    fixed = (np.zeros(3), p.pi, p.armature, friction_vector(p.friction))
    out = {}
    for h in (1e-3, 4e-2):
        o = step(s.q[prr.idx_qa], s.v_a, s.q, *fixed, h, np.zeros(3), 0.0, sim.geometry)
        out[h] = (float(np.asarray(o[5]).ravel()[0]), float(np.asarray(o[3]).ravel()[0]))
    assert out[1e-3][0] == 1.0
    assert out[4e-2][0] == 0.0, out
    # the end's convergent solve closed the loop to its own tolerance: the
    # stage check is what flagged the step
    assert out[4e-2][1] <= CLOSURE_TOLERANCE * max(1.0, prr.characteristic_length), out
