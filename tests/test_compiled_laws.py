"""The sample laws (prr_dyn.control.laws) in the two simulation loops: the
Python loop (the law evaluated sample by sample, the plant step called
from Python) and the compiled closed loop (prr_dyn.simulation.loop: law and
plant in one compiled function, chunks of samples per call).

Each law has one definition, so these tests check the loops, not the laws
(the laws' behaviour: tests/test_law_behaviour.py): every preset, every
built-in controller the thesis runs on it, the first samples of the run
(the motion's start: the trapezoid's acceleration switches, the
estimator's first updates). The same plant and sensors (seeded noise and
quantization) close both loops; the encoder sequences must be identical
and the runs equal to 1e-12 relative. Why 1e-12: the two differ only in
the order of floating-point operations (the compiled code against CasADi's
virtual machine, one fused function against separate calls; measured ≤
3e-14 relative on τ), which the stable closed loop does not amplify; a
state not carried between samples or chunks shows as ~1e-3.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from prr_dyn.control import base, registry
from prr_dyn.control.laws import law_for, spec_for
from prr_dyn.control.pid import PID
from prr_dyn.errors import ClosureError, InputValueError
from prr_dyn.simulation.simulator import Simulator
from prr_dyn.thesis import experiments

#: samples per comparison run: 0.25 s, through the first acceleration phase
#: and its switch to cruise on every preset
SAMPLES = 250

CASES = [(e, c) for e in ("ch4-line", "ch4-quad") for c in ("pid", "sync")] \
    + [(e, c) for e in ("ch5-line", "ch5-quad") for c in ("pid", "as", "adaptive")] \
    + [("ch6-step", "cs"), ("ch6-step", "ct"), ("ch5-line", "ct")]




_SETUPS = {}


def setup_of(prr, name):
    if name not in _SETUPS:
        st = experiments.setup(name, mech=prr)
        _SETUPS[name] = (st, Simulator(prr, st.plant, dt=st.dt))
    return _SETUPS[name]


def make(st, sim, name, **options):
    model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
    ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, st.experiment,
                                 st.reference)
    return registry.make(name, ctx, **options)


def assert_same_run(a, b):
    np.testing.assert_array_equal(a.y, b.y)
    for f in ("tau_cmd", "q", "dq", "q_full", "pose"):
        x, y = getattr(a, f), getattr(b, f)
        assert np.abs(x - y).max() <= 1e-12 * np.abs(x).max(), f


@pytest.mark.parametrize("experiment,controller", CASES)
def test_compiled_law_same_run(prr, experiment, controller):
    st, sim = setup_of(prr, experiment)
    ref = st.reference.head(SAMPLES)
    py = make(st, sim, controller)
    a = sim.run(py, ref, progress=False, compiled=False)
    comp = make(st, sim, controller)
    b = sim.run(comp, ref, progress=False, compiled=True)     # the compiled loop
    assert_same_run(a, b)
    np.testing.assert_array_equal(a.t, b.t)
    for f in ("closure_residual", "velocity_residual"):
        assert getattr(b, f).max() <= 1e-9, f     # the compiled step's loop stays closed
    if controller in ("as", "adaptive"):
        ha, hb = py.history, comp.history
        np.testing.assert_allclose(hb["theta_hat"], ha["theta_hat"], rtol=1e-12)
        np.testing.assert_allclose(hb["P_bound"], ha["P_bound"], rtol=1e-12)
        np.testing.assert_allclose(hb["Q"], ha["Q"], rtol=1e-12)
        assert not np.allclose(ha["theta_hat"][-1], ha["theta_hat"][0])   # it adapted


def test_law_state_written_back(prr):
    """After a compiled run the controller holds the law's final state and
    its logs, and continues the run: its next step equals the law function
    at that state."""
    st, sim = setup_of(prr, "ch5-line")
    ref = st.reference.head(120)
    ctrl = make(st, sim, "as")
    sim.run(ctrl, ref, progress=False, compiled=True)
    law = ctrl.law
    x0 = np.array(ctrl.law_state)
    y = ref.q[-1] + 3e-6
    sample = ref.sample(len(ref) - 1)
    tau_c, _, _ = law.function(x0, y, law.ref.pack({"t": sample.t, "q": sample.q, "dq": sample.dq,
                                                    "ddq": sample.ddq, "ddq_hold": sample.ddq_hold,
                                                    "Jp": sample.Jp}), law.params_of(ctrl))
    tau_p = ctrl.step(sample.t, y, sample)
    np.testing.assert_allclose(np.array(tau_c).ravel(), tau_p, rtol=1e-12)
    theta = ctrl.history["theta_hat"]
    assert theta.shape == (120, 3) and not np.allclose(theta[-1], theta[0])     # the logs loaded
    np.testing.assert_array_equal(ctrl.theta_hat, law.state.unpack(x0)["theta"])


def test_user_controller_has_no_law(prr):
    """A subclass that defines its own ``step`` is not a built-in law: it
    runs in the Python loop; one that keeps the law's step (here another
    ``gains``) keeps the law."""
    class Mine(PID):
        def step(self, t, y, ref):
            return np.zeros(self.n)
    st, sim = setup_of(prr, "ch5-line")
    model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
    ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, None, st.reference)
    class Tweaked(PID):                  # the law's step, another gains()
        def gains(self):
            return {}
    assert spec_for(Mine(ctx)) is None and law_for(Mine(ctx)) is None
    assert spec_for(Tweaked(ctx)) is not None
    assert spec_for(PID(ctx)) is not None
    with pytest.raises(InputValueError, match="no compiled law"):
        sim.run(Mine(ctx), st.reference.head(5), compiled=True)
    r = sim.run(Mine(ctx), st.reference.head(5))            # the Python loop
    assert np.all(r.tau_cmd == 0)


def test_compiled_loop_closure_failure_is_typed(prr):
    """A motion that leaves the workspace raises ClosureError from the compiled
    loop, at the sample where the Python loop raises it."""
    st, sim = setup_of(prr, "ch5-line")
    ref = st.reference.head(60)
    ref = dataclasses.replace(ref, q=ref.q + np.linspace(0, 1.0, 60)[:, None] * [1, -1, 1])
    ref._ddq_hold = st.reference.ddq_hold[:60]
    errors = []
    for compiled in (False, True):
        with pytest.raises(ClosureError) as info:
            sim.run(make(st, sim, "pid", kp=3e6, ki=0, kd=3e4), ref, compiled=compiled)
        errors.append(str(info.value))
    assert errors[0].split("(q_a")[0] == errors[1].split("(q_a")[0], errors


def test_compiled_path_bad_input_is_typed(prr, monkeypatch):
    """A non-finite start or a wrongly shaped parameter block is refused
    before any compiled call (the compiled code reads fixed sizes)."""
    from prr_dyn.simulation import loop
    st, sim = setup_of(prr, "ch5-line")
    ref = st.reference.head(20)
    monkeypatch.setattr(loop.CompiledLoop, "iterate",
                        lambda *a, **k: (_ for _ in ()).throw(AssertionError("compiled call")))
    with pytest.raises(InputValueError, match="q0 holds NaN"):
        sim.run(make(st, sim, "sync"), ref, q0=[np.nan, 0.0, 0.0])
    with pytest.raises(InputValueError, match="dq0 must have shape"):
        sim.run(make(st, sim, "sync"), ref, dq0=np.zeros(2))
    ctrl = make(st, sim, "pid")
    ctrl.kp = np.ones(2)                     # a gain of the wrong shape set after construction
    with pytest.raises(InputValueError, match=r"params.kp must have shape \(3, 1\)"):
        sim.run(ctrl, ref)
    ctrl = make(st, sim, "pid")
    ctrl.ki = np.array([1.0, np.nan, 1.0])   # a non-finite gain
    with pytest.raises(InputValueError, match=r"pid law: parameters holds NaN at index"):
        sim.run(ctrl, ref)
    st6, sim6 = setup_of(prr, "ch6-step")
    ctrl = make(st6, sim6, "cs")
    import types
    K = ctrl.Kd                              # a state matrix of another order set afterwards
    ctrl.Kd = types.SimpleNamespace(A=np.zeros((2, 2)), B=K.B, C=K.C, D=K.D, nx=K.nx)
    with pytest.raises(InputValueError, match=r"params.A must have shape"):
        sim6.run(ctrl, st6.reference.head(20))


@pytest.mark.parametrize("experiment,controller", [("ch5-line", "pid"), ("ch5-line", "ct"),
                                                   ("ch4-line", "sync"), ("ch5-line", "as"),
                                                   ("ch6-step", "cs")])
def test_law_outputs_are_dense(prr, experiment, controller):
    """Compiled code writes outputs by their sparsity: every output of the
    law and of its init must be dense (a structural zero left sparse would
    keep a stale value in the caller's buffer)."""
    st, sim = setup_of(prr, experiment)
    law = law_for(make(st, sim, controller))
    for f in (law.function, law.init):
        assert all(f.sparsity_out(i).is_dense() for i in range(f.n_out())), f.name()


def test_sync_gain_matrices_and_diagonal_rule(prr):
    """The law takes K_r, K_e as full matrices: the default rule's are ∝ Ĥ₀,
    coupled on the P-R-R, ``gain_inertia="diagonal"`` gives their diagonal;
    both reach the law's parameters unchanged."""
    st, sim = setup_of(prr, "ch4-line")
    full, diag = make(st, sim, "sync"), make(st, sim, "sync", gain_inertia="diagonal")
    kr = full.kr
    assert np.abs(kr - np.diag(np.diag(kr))).max() > 1e-3 * np.abs(kr).max()   # coupled gains
    np.testing.assert_allclose(diag.kr, np.diag(np.diag(kr)), rtol=1e-15)
    for c in (full, diag):
        p = c.law.params.unpack(c.law.params_of(c))
        np.testing.assert_array_equal(p["kr"], c.kr)
        np.testing.assert_array_equal(p["ke"], c.ke)


def _one_full_body(prr, joint: int):
    """The 10 parameters of body ``joint`` (1-based) estimated, the rest fixed."""
    from prr_dyn.identification.parameters import ParameterSet, full_set
    full = full_set(prr)
    cols = np.arange(10 * (joint - 1), 10 * joint)
    fixed = full.pi_fixed + full.E[:, np.setdiff1d(np.arange(full.size), cols)] @ \
        full.nominal[np.setdiff1d(np.arange(full.size), cols)]
    return ParameterSet(tuple(full.names[c] for c in cols), tuple(full.units[c] for c in cols),
                        full.E[:, cols], fixed, full.nominal[cols])


def test_full_body_projection_keeps_the_body_consistent(prr):
    """A-S estimating a full body's 10 parameters projects its pseudo-inertia
    onto the PSD cone by the fixed-operation Jacobi projection inside the
    law: the law exists, θ̂ moves, and over the run every θ̂ is a physically
    consistent body (pseudo-inertia eigenvalues ≥ −1e-12 of its largest:
    the Jacobi sweeps' round-off)."""
    from prr_dyn.identification.consistency import pseudo_inertia
    st, sim = setup_of(prr, "ch5-line")
    ref = st.reference.head(40)
    pset = _one_full_body(prr, prr.model.njoints - 1)
    ctrl = make(st, sim, "as", parameter_set=pset, theta0=pset.nominal)
    assert law_for(ctrl) is not None and ctrl.estimator.projection.full_bodies
    sim.run(ctrl, ref, progress=False, compiled=False)
    theta = ctrl.history["theta_hat"]
    assert not np.allclose(theta[-1], theta[0])
    for th in theta:
        ev = np.linalg.eigvalsh(pseudo_inertia(th))
        assert ev.min() >= -1e-12 * ev.max()


def test_projection_that_may_bisect_is_refused(prr):
    """A parameter that is neither a mass, a friction coefficient nor a full
    body (here one inertia entry of a body) can leave Θ after a clip and
    would need a bisection, which the law does not express: the controller
    is refused with the reason and what to estimate instead; a box instead
    of the projection has a law. The thesis's mass set has a law."""
    from prr_dyn.control.laws import unsupported
    from prr_dyn.identification.parameters import ParameterSet, full_set
    st, sim = setup_of(prr, "ch5-line")
    ref = st.reference.head(20)
    full = full_set(prr)
    k = 10 * (prr.model.njoints - 2) + 4                       # I_xx of the last body
    others = np.setdiff1d(np.arange(full.size), [k])
    pset = ParameterSet((full.names[k],), (full.units[k],), full.E[:, [k]],
                        full.E[:, others] @ full.nominal[others], full.nominal[[k]])
    opts = {"parameter_set": pset, "theta0": pset.nominal}
    ctrl = make(st, sim, "as", **opts)
    assert law_for(ctrl) is None and "may need to bisect" in unsupported(ctrl)
    assert law_for(make(st, sim, "as")) is not None
    for compiled in (None, False):
        with pytest.raises(InputValueError, match="may need to bisect"):
            sim.run(make(st, sim, "as", **opts), ref, progress=False, compiled=compiled)
    box = make(st, sim, "as", theta_bounds=(pset.nominal * 0.5, pset.nominal * 2), **opts)
    assert law_for(box) is not None


def test_parameter_set_too_large_to_compile_runs_uncompiled(prr):
    """Above MAX_PARAMETERS the compiled loop is not built (the reason names
    the count): the P-R-R's full set (90 parameters) runs the same law in
    the Python loop, and ``compiled=True`` is refused."""
    from prr_dyn.control.laws import uncompiled
    from prr_dyn.control.laws.adaptive import MAX_PARAMETERS
    from prr_dyn.identification.parameters import full_set
    st, sim = setup_of(prr, "ch5-line")
    pset = full_set(prr)
    assert pset.size > MAX_PARAMETERS
    ctrl = make(st, sim, "as", parameter_set=pset, theta0=pset.nominal)
    assert f"{pset.size} parameters" in uncompiled(ctrl)
    r = sim.run(ctrl, st.reference.head(5), progress=False)
    assert np.all(np.isfinite(r.tau_cmd)) and ctrl.history["theta_hat"].shape == (5, pset.size)
    with pytest.raises(InputValueError, match=f"{pset.size} parameters"):
        sim.run(make(st, sim, "as", parameter_set=pset, theta0=pset.nominal),
                st.reference.head(5), progress=False, compiled=True)


def test_jacobi_projection_equals_eigh():
    """The fixed-iteration projection (6 Jacobi sweeps) against LAPACK's eigh:
    the nearest PSD pseudo-inertia V max(Λ, 0) Vᵀ of random symmetric,
    repeated-eigenvalue, widely scaled (1e-6..1e2) and already consistent J.
    Tolerance 1e-13 ‖J‖_max: both are backward stable (~10 ε ‖J‖); measured
    ≤ 4e-15."""
    from prr_dyn.identification.consistency import body_projection, parameters_of_pseudo_inertia, pseudo_inertia
    f = body_projection()
    rng = np.random.default_rng(3)
    for trial in range(400):
        Q, _ = np.linalg.qr(rng.normal(size=(4, 4)))
        spectra = (rng.normal(size=4), [1.0, 1.0, -1.0, 2.0], [1e-6, 3.0, -1e-3, 1e2],
                   [0.5, 0.2, 0.1, 2.0])
        J = Q @ np.diag(spectra[trial % 4]) @ Q.T
        pi = parameters_of_pseudo_inertia(J)
        ev, V = np.linalg.eigh(pseudo_inertia(pi))
        want = parameters_of_pseudo_inertia((V * np.maximum(ev, 0.0)) @ V.T)
        got = np.asarray(f(pi)).ravel()
        assert np.abs(got - want).max() <= 1e-13 * np.abs(J).max(), trial
        assert np.linalg.eigvalsh(pseudo_inertia(got))[0] >= -1e-13 * np.abs(J).max()


def test_round_off_fixed_part_is_consistent():
    """A mass set of every link of a Gough-Stewart leaves π_fixed = π − E m
    at round-off (−1e-17 kg m² eigenvalues of bodies whose whole mass is
    estimated): the check counts it consistent (tolerance relative to the
    body's nominal trace), so the projection is the clip at 0 kg and the
    compiled law applies; exact zeros stay consistent and a real negative
    mass does not."""
    import pinocchio as pin

    from prr_dyn.identification.consistency import ConsistencyProjection
    from prr_dyn.identification.parameters import link_inertia, mass_set
    from prr_dyn.model.mechanism import load
    mech = load("stewart")
    links = [f.name for f in mech.model.frames if f.type == pin.FrameType.BODY
             and f.parentJoint > 0 and link_inertia(mech, f.name)[1].mass > 0]
    pset = mass_set(mech, {f"m_{k}": (k,) for k in links})
    proj = ConsistencyProjection(pset)
    g = pset.size
    np.testing.assert_array_equal(proj.fixed_floor(), np.zeros(g))
    assert proj.check(np.zeros(g)) and proj.check(pset.nominal)
    bad = pset.nominal.copy()
    bad[0] = -1e-3
    assert not proj.check(bad)
    np.testing.assert_array_equal(proj(bad, pset.nominal), np.maximum(bad, 0.0))


def test_loop_functions_share_one_c_file(tmp_path):
    """The compiled loop's chunks all map the same body, which calls the
    plant step: written into one C file the step's code appears once, where
    one file per function repeats it in each (what made a 6-UPS loop
    library 16 MB and its compile minutes long)."""
    import casadi as ca

    from prr_dyn.symbolic import codegen
    x, X = ca.SX.sym("x", 3), ca.MX.sym("X", 3)
    step = ca.Function("shared_step", [x], [ca.sin(x) * ca.dot(ca.cos(x), x)])
    body = ca.Function("body", [X], [step(X) + X])
    funcs = {f"chunk{K}": body.mapaccum(K) for K in (1, 10, 100)}
    one, _ = codegen.generate_sources(codegen.prefixed_functions(funcs, "t"), tmp_path / "one",
                                      "lib", one_file=True)
    many, _ = codegen.generate_sources(codegen.prefixed_functions(funcs, "t"), tmp_path / "many",
                                       "lib")
    assert len(one) == 1 and len(many) == 3
    src = next(iter(one.values())).read_text()
    assert all(f"t_{k}(" in src for k in funcs)                   # every function is in it
    per_file = [p.read_text().count("sin(") for p in many.values()]
    assert per_file[0] > 0 and per_file == [per_file[0]] * 3     # the step in every file
    assert src.count("sin(") == per_file[0]                       # and once in the one file


def test_ball_joint_mechanism_runs_its_law_uncompiled():
    """A mechanism with a ball joint (nq = 9 ≠ nv = 8: the joint's unit
    quaternion) has laws (the closure's warm start carries nq coordinates)
    but no compiled loop (it carries q as nv numbers; the reason names nq
    and nv, so ``Simulator.run`` takes the Python loop). The A-S law (the
    one with the most model queries: closure, Slotine-Li and momentum
    regressors), stepped by hand on readings around the neutral pose, gives
    finite forces that respond to the error, and a unit quaternion in its
    warm start."""
    from pathlib import Path

    import prr_dyn
    from prr_dyn.control.laws import uncompiled
    from prr_dyn.simulation import trajectory
    from prr_dyn.simulation.simulator import drive_armature
    root = Path(__file__).parent / "data" / "example_parallel_robots" / "5bar_linkage_iso6d"
    mech = prr_dyn.load(root / "robot.urdf", root / "robot.yaml")
    nq, nv = mech.model.nq, mech.model.nv
    assert nq == nv + 1
    qa0 = mech.neutral[mech.idx_qa]
    ref = trajectory.constant_reference(mech, qa0, 10)
    model = base.ControllerModel(mech, drive_armature(mech))
    ctx = base.ControllerContext(mech, model, 1e-3, np.full(mech.n, np.inf), None, ref)
    # explicit gains: the rule refuses this mechanism (its 1e-2 N m chatter
    # bound is below one encoder count's force at any ω)
    ctrl = registry.make("as", ctx, bandwidth=50.0)
    assert f"nq = {nq} != nv = {nv}" in uncompiled(ctrl)
    ctrl.reset(0.0, qa0, ref.sample(0))
    taus = [ctrl.step(k * 1e-3, qa0 + (1e-3 if k > 4 else 0.0), ref.sample(k)) for k in range(10)]
    assert np.all(np.isfinite(taus))
    assert np.abs(taus[-1] - taus[4]).max() > 0                    # the error moved the force
    q = ctrl.law.state.unpack(ctrl.law_state)["q_guess"]
    assert q.shape == (nq,)
    quaternions = [q[mech.model.joints[j].idx_q:mech.model.joints[j].idx_q + 4]
                   for j in range(1, mech.model.njoints) if mech.model.joints[j].nq == 4]
    # the closure's Newton steps are group steps (exp map): the norm stays 1 to
    # round-off, a few ulps per step over 10 samples (1e-12 leaves 4 orders)
    assert quaternions and all(abs(np.linalg.norm(x) - 1) < 1e-12 for x in quaternions)


def test_loop_functions_are_hot():
    """The compiled loop's law and chunks are per-sample code: they compile
    with the per-sample flags (-O1 below the size limit), not -O0."""
    from prr_dyn.simulation.loop import CHUNKS
    from prr_dyn.symbolic.build import HOT
    assert {"law", *(f"chunk{K}" for K in CHUNKS)} <= HOT
