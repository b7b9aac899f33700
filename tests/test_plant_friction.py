"""Drive friction, computation delay and drive lag in the plant; the URDF's friction
declaration; the named plant profiles (prr_dyn.simulation.plants)."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

import prr_dyn
from prr_dyn import errors
from prr_dyn.cli import main as cli_main
from prr_dyn.control import base, registry
from prr_dyn.control.base import Controller, ControllerContext, ControllerModel, ZeroController
from prr_dyn.model.drive_lag import lag_coefficients, lag_step
from prr_dyn.model.friction import DriveFriction
from prr_dyn.model.mechanism import builtin_path
from prr_dyn.simulation import plants
from prr_dyn.simulation.batch import simulate_batch
from prr_dyn.simulation.simulator import PlantConfig, SensorConfig, Simulator
from prr_dyn.symbolic.step import friction_vector
from prr_dyn.thesis import experiments

#: Lab-like friction on the three P-R-R sliders (N s/m, N, N, m/s, m/s).
FRICTION = DriveFriction.make(3, viscous=[58.0, 60.0, 62.0], coulomb=[40.0, 35.0, 45.0],
                              static=[52.0, 50.0, 55.0], stribeck_velocity=0.01, smoothing=0.004)


def _model_h(prr, sim, s):
    """H + diag(armature) and C q̇ + G at the consistent state s, from the
    step library's controller-model query (the URDF's π)."""
    m = sim.res.step.model
    out = m(s.q_a, s.v_a, np.zeros(3), s.q, sim.plant.armature)
    H, C, G = (np.array(out[i], float) for i in (2, 3, 4))
    return H, C @ s.v_a + G.ravel()


def test_plant_friction_force_is_drive_friction(prr):
    """plant_fd without friction minus plant_fd with it is (H + J)⁻¹ f(q̇_a),
    f = DriveFriction.force, at velocities on both sides of the Stribeck
    dip and inside the smoothing band. 1e-10 relative: two exact solves of
    the same 3×3 system (cond(H) ~ 1e2), round-off ~1e-14."""
    sim = Simulator(prr)
    fd = sim.res.step.plant_fd
    tau = np.array([20.0, -5.0, 7.0])
    for v in ([0.1, -0.05, 0.02], [0.003, -0.008, 0.0005]):
        s = prr.state([0.01, -0.005, 0.008], v)
        free = np.array(fd(s.q, s.v_a, tau, sim.plant.pi, sim.plant.armature,
                             friction_vector(DriveFriction.none(3)), sim.geometry), float).ravel()
        rubbed = np.array(fd(s.q, s.v_a, tau, sim.plant.pi, sim.plant.armature,
                               friction_vector(FRICTION), sim.geometry), float).ravel()
        H, _ = _model_h(prr, sim, s)
        expected = np.linalg.solve(H, FRICTION.force(s.v_a))
        assert np.abs(expected).min() > 1e-2            # the friction acts: not vacuous (m/s²)
        np.testing.assert_allclose(free - rubbed, expected, rtol=1e-10, atol=1e-12)


def test_ideal_plant_is_the_viscous_drive(prr):
    """The ideal plant: the transmissions' viscous damping N²b_m only, no
    Coulomb or static friction, no delay; its plant_fd is
    (H + J)⁻¹(τ − C q̇ − G − b q̇), the plant before friction existed
    (1e-10 relative: round-off of the same solve). The same run as before
    the friction input, bit for bit, was measured (docs/plant.md)."""
    st = experiments.setup("ch5-line", mech=prr)
    plant = plants.plant_profile(st, "ideal", 5)
    assert plant is st.plant and plant.delay == 0
    reduction = 2 * math.pi / 0.006
    np.testing.assert_allclose(plant.damping, reduction ** 2 * 7.559e-6, rtol=1e-12)
    assert not plant.friction.coulomb.any() and not plant.friction.static.any()
    sim = Simulator(prr, plant)
    s = prr.state([0.01, -0.005, 0.008], [0.1, -0.05, 0.02])
    tau = np.array([20.0, -5.0, 7.0])
    H, bias = _model_h(prr, sim, s)
    got = np.array(sim.res.step.plant_fd(s.q, s.v_a, tau, plant.pi, plant.armature,
                                           friction_vector(plant.friction), sim.geometry),
                   float).ravel()
    np.testing.assert_allclose(got, np.linalg.solve(H, tau - bias - plant.damping * s.v_a),
                               rtol=1e-10, atol=1e-12)


def _energy(mech, r, k, arm):
    s = mech.state(r.q[k], r.dq[k], r.q_full[k])
    d = mech.model.createData()
    return pin.computeKineticEnergy(mech.model, d, s.q, s.v) + 0.5 * np.sum(arm * r.dq[k] ** 2) \
        + pin.computePotentialEnergy(mech.model, d, s.q)


def test_coulomb_friction_dissipates(prr):
    """τ = 0 with lab-like friction, started at 0.12-0.2 m/s: the energy
    never rises (dissipation q̇ᵀf(q̇) ≥ 0, joint by joint) until the drives
    stop, and while every slider moves faster than 10 ε (the first ~38 ms,
    where tanh(v/ε) is saturated and the motion smooth) the energy drop
    is the dissipated work ∫ q̇ᵀ f dt (composite Simpson) to 1e-8 of it:
    RK4's and Simpson's errors are O(h⁴) on the deceleration's time scale
    v/a ≈ 50 ms, measured 7e-11; a friction force wrong by 1e-8 of itself
    would show. The friction removes ~70 % of the energy in that window."""
    from scipy.integrate import simpson
    plant = PlantConfig.default(prr, friction=FRICTION, force_limit=np.inf)
    sim = Simulator(prr, plant, SensorConfig.exact())
    ctx = ControllerContext(prr, ControllerModel(prr, plant.armature, resources=sim.res), 1e-3,
                            plant.force_limit)
    v0 = np.array([0.2, -0.16, 0.12])
    r = sim.run(ZeroController(ctx), steps=300, dq0=v0)
    E = np.array([_energy(prr, r, k, plant.armature) for k in range(301)])
    power = np.einsum("ki,ki->k", r.dq, np.array([FRICTION.force(v) for v in r.dq]))
    assert np.all(power >= 0)
    # energy never rises: round-off of E (~1e-16 of E(0)) is the only slack
    assert np.all(np.diff(E) <= 1e-12 * E[0])
    assert np.abs(r.dq[-1]).max() < 1e-3 * np.abs(v0).max()       # the drives stopped
    fast = np.flatnonzero(np.abs(r.dq).min(axis=1) < 10 * FRICTION.smoothing.max())[0]
    ks = np.arange(2, min(fast, 41), 2)
    assert ks.size >= 5
    dissipated = np.array([simpson(power[:k + 1], x=r.t[:k + 1]) for k in ks])
    drop = E[0] - E[ks]
    assert dissipated[-1] > 0.5 * E[0]                               # not vacuous
    assert np.abs(drop - dissipated).max() <= 1e-8 * dissipated[-1]


class OpenLoop(Controller):
    """τ_k = U[k] (a fixed sequence, blind to the readings)."""
    name = "open_loop"

    def __init__(self, context, U):
        super().__init__(context)
        self.U = U

    def compute(self, t, y, dy, ref):
        return self.U[int(round(t / self.dt))].copy()


def test_delay_shifts_the_applied_force_by_one_sample(prr):
    """An open-loop force sequence U under a one-sample delay gives exactly
    the run of the sequence (0, U_0, U_1, ...) without delay: same q, q̇,
    readings, to the last bit (the same compiled step gets the same
    inputs), and the applied force is the commanded one a sample late."""
    st = experiments.setup("ch5-line", mech=prr)
    N = 120
    t = np.arange(N) * st.dt
    U = np.column_stack([30 * np.sin(40 * t), -20 * np.cos(25 * t), 15 * np.sin(60 * t + 1)])
    shifted = np.vstack([np.zeros(3), U[:-1]])
    runs = []
    for delay, seq in ((1, U), (0, shifted)):
        plant = dataclasses.replace(st.plant, friction=FRICTION, delay=delay)
        sim = Simulator(prr, plant)
        ctx = ControllerContext(prr, ControllerModel(prr, plant.armature, resources=sim.res),
                                st.dt, plant.force_limit)
        runs.append(sim.run(OpenLoop(ctx, seq), steps=N - 1))
    late, early = runs
    np.testing.assert_array_equal(late.tau[0], np.zeros(3))
    np.testing.assert_array_equal(late.tau[1:], U[:-1])
    for f in ("q", "dq", "q_full", "y", "tau"):
        np.testing.assert_array_equal(getattr(late, f), getattr(early, f), err_msg=f)


@pytest.mark.parametrize("delay", [0, 1])
def test_drive_lag_applies_the_lagged_force(prr, delay):
    """An open-loop force sequence U through a drive of lag T_a (and the
    delay) gives exactly the run of the sequence the lag makes of it
    (lag_step applied to U, or to (0, U_0, ...) under the delay, from ℓ = 0)
    without lag: same q, q̇, readings to the last bit, the logged applied
    force that sequence; and the lag is not the identity (T_a = 1 ms)."""
    st = experiments.setup("ch5-line", mech=prr)
    N, T_a = 120, 1e-3
    t = np.arange(N) * st.dt
    U = np.column_stack([30 * np.sin(40 * t), -20 * np.cos(25 * t), 15 * np.sin(60 * t + 1)])
    received = np.vstack([np.zeros(3), U[:-1]]) if delay else U
    a, b = lag_coefficients(T_a, st.dt)
    lagged, ell = np.zeros_like(U), np.zeros(3)
    for k in range(N):
        lagged[k], ell = lag_step(received[k], ell, a, b)
    runs = []
    for lag, d, seq in ((T_a, delay, U), (0.0, 0, lagged)):
        plant = dataclasses.replace(st.plant, friction=FRICTION, delay=d, drive_lag=lag)
        sim = Simulator(prr, plant)
        ctx = ControllerContext(prr, ControllerModel(prr, plant.armature, resources=sim.res),
                                st.dt, plant.force_limit)
        runs.append(sim.run(OpenLoop(ctx, seq), steps=N - 1))
    slow, direct = runs
    np.testing.assert_array_equal(slow.tau, lagged)
    for f in ("q", "dq", "q_full", "y", "tau"):
        np.testing.assert_array_equal(getattr(slow, f), getattr(direct, f), err_msg=f)
    assert np.abs(lagged - received).max() > 1.0     # N: the lag changes the force


def _controller(st, sim, name, options=None):
    model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
    ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, st.experiment,
                                 st.reference)
    return registry.make(name, ctx, **st.experiment.controller_options(name), **(options or {}))


@pytest.mark.parametrize("controller,told", [("pid", False), ("as", True)])
def test_compiled_loop_equals_python_loop_on_the_lab_plant(prr, controller, told):
    """ch5-line on the lab plant (friction, payload draw, delay, drive lag;
    A-S with its prediction told the delay and the lag): the
    compiled loop and the Python loop read the same encoder values and run
    to 1e-12 relative. Why 1e-12: they differ only in the order of
    floating-point operations in the law (measured ≤ 3e-14 on τ without
    friction), which the stable loop does not amplify; a missing delay or
    friction term shows as ~1e-3. The passive joints of q_full come from
    each loop's own closure solve, Newton stopped at |Φ| ≤ 1e-14 L: they
    agree to that tolerance times the closure's conditioning, 1e-11
    relative (measured 1.2e-12 with A-S while its τ, q agree to 3e-16)."""
    st = experiments.setup("ch5-line", mech=prr)
    st.plant = plants.plant_profile(st, "lab", 2)
    assert st.plant.delay == 1 and st.plant.friction.coulomb.min() > 0 and st.plant.drive_lag > 0
    sim = Simulator(prr, st.plant, dt=st.dt)
    told = {"delay": 1, "drive_lag": st.plant.drive_lag} if told else {}
    a = sim.run(_controller(st, sim, controller, told), st.reference, compiled=True, progress=False)
    b = sim.run(_controller(st, sim, controller, told), st.reference, compiled=False, progress=False)
    np.testing.assert_array_equal(a.y, b.y)
    for f, tol in (("tau_cmd", 1e-12), ("tau", 1e-12), ("q", 1e-12), ("dq", 1e-12), ("q_full", 1e-11)):
        x, y = getattr(a, f), getattr(b, f)
        assert np.abs(x - y).max() <= tol * np.abs(x).max(), f
    np.testing.assert_array_equal(a.tau[0], np.zeros(3))     # the delay: nothing before τ_0


def test_batch_runs_plants_with_different_friction(prr):
    """One batch, ideal and lab plants side by side (friction, delay and
    drive lag differ): each run is the single compiled run of its plant,
    to the last bit."""
    st = experiments.setup("ch5-line", mech=prr)
    lab = plants.plant_profile(st, "lab", 0)
    assert st.plant.drive_lag == 0 and lab.drive_lag > 0
    b = simulate_batch(st, "pid", plants=[st.plant, lab], signals=True, threads=1)
    for res, plant in zip(b.results, (st.plant, lab), strict=True):
        sim = Simulator(prr, plant, dt=st.dt)
        one = sim.run(_controller(st, sim, "pid"), st.reference, compiled=True, progress=False)
        for f in ("y", "q", "tau_cmd", "tau"):
            np.testing.assert_array_equal(getattr(res, f), getattr(one, f), err_msg=f)
    assert b.metrics["max_abs_error_x_mm"][1] > b.metrics["max_abs_error_x_mm"][0]


def _stick_rate_by_hand(mech, friction, dt):
    """h max(F_s, F_c) / (ε m_i) per drive, m_i = 1/(H + J)⁻¹_ii the apparent
    mass at neutral with the other joints free (docs/plant.md, "Integrator"),
    H by Pinocchio's crba through the closure (``mech.state``)."""
    H = mech.state(mech.neutral[mech.idx_qa], backend="pinocchio").H + np.diag(mech.drive_armature)
    return dt * np.maximum(friction.static, friction.coulomb) * np.diag(np.linalg.inv(H)) \
        / friction.smoothing


def test_lab_profile_draws_depend_on_the_variation_only(prr):
    """The lab plant as docs/plant.md specifies it: same variation → same
    plant; the carried mass (the task frame's body) uniform within ± 2 % of
    the platform's over the variations, every other body unchanged; 40 N
    Coulomb friction on each slider and its 50 N s/m added to the viscous
    part, each times its identified factor; the identified delay; a stick
    rate below 1 (one accurate RK4 substep)."""
    st = experiments.setup("ch4-line", mech=prr)
    a, a2 = (plants.plant_profile(st, "lab", 3) for _ in range(2))
    np.testing.assert_array_equal(a.pi, a2.pi)
    j = prr.model.frames[prr.task_frame].parentJoint
    m0 = st.plant.pi[10 * (j - 1)]
    draws = [plants.plant_profile(st, "lab", k) for k in range(16)]
    rel = np.array([(p.pi[10 * (j - 1)] - m0) / m0 for p in draws])
    assert np.abs(rel).max() <= 0.02                       # docs/plant.md: ± 2 %
    # 16 uniform draws: the range covers more than a third of the ± 2 % band
    # unless the draws are not spread (P < 1e-6 for a uniform law)
    assert rel.max() - rel.min() > 0.04 / 3 and len(set(rel)) == 16
    others = np.delete(np.arange(st.plant.pi.size), np.arange(10 * (j - 1), 10 * j))
    np.testing.assert_array_equal(a.pi[others], st.plant.pi[others])
    assert a.delay == plants.LAB_DELAY
    np.testing.assert_allclose(a.friction.coulomb, 40.0 * plants.LAB_FRICTION_SCALE, rtol=1e-12)
    np.testing.assert_allclose(a.damping - st.plant.damping, 50.0 * plants.LAB_VISCOUS_SCALE, rtol=1e-12)
    assert _stick_rate_by_hand(prr, a.friction, st.dt).max() < 1.0
    with pytest.raises(errors.InputValueError, match="unknown plant profile 'bench'"):
        plants.plant_profile(st, "bench")


def test_lab_friction_of_other_mechanisms_keeps_the_step_accurate(five_bar):
    """A mechanism without a named lab drive (docs/plant.md): Coulomb
    friction 1 % of its effort limit added to the declared, break-away 1.3
    times that, ε raised (never lowered) so that the stick rate
    h F_s/(ε m) ≤ 0.5; the rate computed here from Pinocchio's H. 1e-12:
    round-off of the rescaling of ε, which makes the bound an equality at
    the stiffest drive."""
    fr = plants.lab_friction(five_bar)
    declared = five_bar.drive_friction
    lim = np.asarray(five_bar.model.effortLimit)[five_bar.idx_a]
    np.testing.assert_allclose(fr.coulomb - declared.coulomb, 0.01 * lim, rtol=1e-12)
    np.testing.assert_allclose(fr.static - declared.static, 1.3 * 0.01 * lim, rtol=1e-12)
    assert np.all(fr.smoothing >= declared.smoothing)
    rate = _stick_rate_by_hand(five_bar, fr, 1e-3)
    assert rate.max() <= 0.5 * (1 + 1e-12)
    raised = fr.smoothing > declared.smoothing
    assert raised.any()                                  # the five-bar's light links need it
    np.testing.assert_allclose(rate[raised], 0.5, rtol=1e-12)   # raised just enough


def test_run_cli_refuses_an_unknown_plant(capsys):
    assert cli_main(["run", "ch4-line", "--plant", "bench"]) == 2
    assert "unknown plant profile (known: ideal, lab)" in capsys.readouterr().err


# ---------------------------------------------------------------------------
# the URDF's declaration
# ---------------------------------------------------------------------------

def _prr_with(tmp_path, *, dynamics="", motor="", extension=""):
    """The built-in P-R-R's URDF with ``dynamics`` inside joint slider_1,
    ``motor`` inside the first transmission's actuator, ``extension`` before
    </robot>."""
    xml = builtin_path("prr.urdf").read_text()
    xml = xml.replace('<limit lower="-0.2" upper="0.2" effort="4000.0" velocity="0.5"/>',
                      '<limit lower="-0.2" upper="0.2" effort="4000.0" velocity="0.5"/>' + dynamics, 1)
    xml = xml.replace("<motorDamping>7.559e-06</motorDamping>",
                      "<motorDamping>7.559e-06</motorDamping>" + motor, 1)
    xml = xml.replace("</robot>", extension + "</robot>")
    path = tmp_path / "prr_friction.urdf"
    path.write_text(xml)
    return path


def test_urdf_friction_declaration(tmp_path):
    """Joint side (<dynamics>), motor side (<motorFriction>, reflected by N)
    and the <friction> extension add up to mech.drive_friction; the other
    sliders keep the transmission's viscous damping alone."""
    path = _prr_with(tmp_path, dynamics='<dynamics damping="2.5" friction="3"/>',
                     motor="<motorFriction>0.02</motorFriction>",
                     extension='<friction joint="slider_1" static="30" stribeck_velocity="0.02" '
                               'smoothing="0.002"/>')
    mech = prr_dyn.load(path)
    fr = mech.drive_friction
    N = 2 * math.pi / 0.006
    np.testing.assert_allclose(fr.viscous, [2.5 + N ** 2 * 7.559e-6] + [N ** 2 * 7.559e-6] * 2,
                               rtol=1e-14)
    np.testing.assert_allclose(fr.coulomb, [3 + N * 0.02, 0, 0], rtol=1e-14)
    np.testing.assert_allclose(fr.static, [30, 0, 0])
    np.testing.assert_allclose(fr.stribeck_velocity, [0.02, 0.01, 0.01])
    np.testing.assert_allclose(fr.smoothing, [0.002, 1e-3, 1e-3])
    np.testing.assert_array_equal(mech.drive_damping, fr.viscous)
    np.testing.assert_array_equal(PlantConfig.default(mech).friction.coulomb, fr.coulomb)


@pytest.mark.parametrize("kw,error,match", [
    (dict(extension='<friction joint="slider_1" static="-1"/>'), errors.JointDefinitionError,
     r"joint 'slider_1' has friction static -1; it must be >= 0"),
    (dict(extension='<friction joint="slider_1" smoothing="0"/>'), errors.JointDefinitionError,
     r"joint 'slider_1' has friction smoothing 0; it must be > 0"),
    (dict(extension='<friction joint="slider_9" static="1"/>'), errors.JointDefinitionError,
     r"<friction joint='slider_9'> names no joint"),
    (dict(extension='<friction joint="slider_1" stribeck_velocity="nan"/>'), errors.ModelFileError,
     r"<friction joint='slider_1'> stribeck_velocity='nan' is not a finite number"),
    (dict(extension='<friction joint="slider_1" coulomb="3"/>'), errors.JointDefinitionError,
     r"unknown attributes \['coulomb'\]"),
    (dict(extension='<friction joint="elbow_1" static="1"/>'), errors.JointDefinitionError,
     r"'elbow_1' is not an actuated joint"),
    (dict(dynamics='<dynamics friction="-2"/>'), errors.JointDefinitionError,
     r"joint 'slider_1' has negative friction"),
    (dict(dynamics='<dynamics damping="nan"/>'), errors.ModelFileError,
     r"joint 'slider_1' <dynamics> damping='nan' is not 1 finite number"),
    (dict(motor="<motorFriction>-0.1</motorFriction>"), errors.ModelFileError,
     r"transmission 'slider_1_transmission' has a negative <motorFriction>"),
])
def test_urdf_friction_bad_input(tmp_path, kw, error, match):
    with pytest.raises(error, match=match):
        prr_dyn.load(_prr_with(tmp_path, **kw))


def test_passive_joint_dynamics_is_noted(tmp_path):
    """<dynamics> on a passive joint is not simulated, and the load report says so."""
    xml = builtin_path("prr.urdf").read_text().replace(
        '<limit lower="-3.141592653589793" upper="3.141592653589793" effort="0.0" velocity="20.0"/>',
        '<limit lower="-3.141592653589793" upper="3.141592653589793" effort="0.0" velocity="20.0"/>'
        '<dynamics damping="0.01"/>', 1)
    path = tmp_path / "prr_passive.urdf"
    path.write_text(xml)
    mech = prr_dyn.load(path)
    assert any("'elbow_1'" in note and "not simulated" in note for note in mech.load_report.notes)
    assert not mech.drive_friction.coulomb.any()


def test_plant_config_checks_friction_and_delay(prr):
    """``damping`` sets the viscous part of the declared friction; delay is
    0 or 1; friction and damping together, or a friction of the wrong size,
    are refused."""
    p = PlantConfig.default(prr, damping=2.0)
    np.testing.assert_array_equal(p.damping, [2.0, 2.0, 2.0])
    np.testing.assert_array_equal(p.friction.smoothing, prr.drive_friction.smoothing)
    with pytest.raises(errors.InputValueError, match="delay must be 0 or 1"):
        dataclasses.replace(p, delay=2)
    with pytest.raises(errors.InputValueError, match="not both"):
        PlantConfig.default(prr, damping=1.0, friction=FRICTION)
    with pytest.raises(errors.InputValueError, match="friction is for 2 drives"):
        PlantConfig.default(prr, friction=DriveFriction.none(2))
    with pytest.raises(errors.InputValueError, match="must be a DriveFriction"):
        dataclasses.replace(p, friction=np.zeros(15))
