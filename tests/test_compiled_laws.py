"""Compiled sample laws (prr_dyn.control.laws) and the compiled closed loop
(prr_dyn.simulation.loop) against the Python references.

Every preset, every built-in controller the thesis runs on it, the first
samples of the run (the motion's start: the trapezoid's acceleration
switches, the estimator's first updates). The same plant and sensors
(seeded noise and quantization) close both loops; the encoder sequences
must be identical and the runs equal to 1e-12 relative. Why 1e-12: the two
differ only in the order of floating-point operations (CasADi's symbolic
QR against LAPACK for J_p (J_p^d)⁻¹, the estimator's 3×3 solve and
inverse; measured ≤ 3e-14 relative on τ), which the stable closed loop
does not amplify; a wrong sign or a missed state update shows as ~1e-3.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from prr_dyn.control import base, registry
from prr_dyn.control.laws import law_for, spec_for
from prr_dyn.control.laws.controller import LawController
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
    """After a run the wrapped Python controller holds the law's final state:
    it continues the run exactly as the compiled law would."""
    st, sim = setup_of(prr, "ch5-line")
    ref = st.reference.head(120)
    wrapped = LawController(make(st, sim, "as"))
    sim.run(wrapped, ref, progress=False)
    wrapped.finish(ref.t)
    py = wrapped.python
    law = wrapped.law
    y = ref.q[-1] + 3e-6
    sample = ref.sample(len(ref) - 1)
    x0 = law.state_of(py)
    np.testing.assert_array_equal(x0, wrapped.fast.inputs[0])
    tau_c, _, _ = law.function(x0, y, law.ref.pack({"t": sample.t, "q": sample.q, "dq": sample.dq,
                                                    "ddq": sample.ddq, "ddq_hold": sample.ddq_hold,
                                                    "Jp": sample.Jp}), law.params_of(py))
    tau_p = py.step(sample.t, y, sample)
    np.testing.assert_allclose(np.array(tau_c).ravel(), tau_p, rtol=1e-12)


def test_user_controller_has_no_law(prr):
    """A subclass is not a built-in law (it may change any step): it runs in Python."""
    class Mine(PID):
        def compute(self, t, y, dy, ref):
            return np.zeros(self.n)
    st, sim = setup_of(prr, "ch5-line")
    model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
    ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, None, st.reference)
    class Tweaked(PID):                  # same compute, another gains(): still user code
        pass
    assert spec_for(Mine(ctx)) is None and law_for(Mine(ctx)) is None
    assert spec_for(Tweaked(ctx)) is None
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
def test_compiled_init_equals_reset(prr, experiment, controller):
    """init(y0, r0, p, q_guess) is the state the Python reset leaves."""
    from prr_dyn.control.laws import reference_rows
    st, sim = setup_of(prr, experiment)
    ctrl = make(st, sim, controller)
    law = law_for(ctrl)
    y0 = st.reference.q[0] + np.array([1.5e-6, -3e-6, 0.0])
    ctrl.reset(0.0, y0, st.reference.sample(0))
    x_py = law.state_of(ctrl)
    x0, ok = law.init(y0, reference_rows(st.reference)[0], law.params_of(ctrl), st.reference.q_full[0])
    assert float(ok) == 1.0
    np.testing.assert_allclose(np.array(x0).ravel(), x_py, rtol=1e-12, atol=1e-15)
    # compiled code writes outputs by their sparsity: every output must be dense
    for f in (law.function, law.init):
        assert all(f.sparsity_out(i).is_dense() for i in range(f.n_out())), f.name()


def test_sync_gain_matrices_and_diagonal_rule(prr):
    """The law takes K_r, K_e as full matrices: with the default rule (∝ Ĥ₀,
    coupled on the P-R-R) and with ``gain_inertia="diagonal"`` it runs the
    Python reference's loop (identical readings, 1e-12 as above)."""
    st, sim = setup_of(prr, "ch4-line")
    ref = st.reference.head(120)
    kr = make(st, sim, "sync").kr
    assert np.abs(kr - np.diag(np.diag(kr))).max() > 1e-3 * np.abs(kr).max()   # coupled gains
    for opts in ({}, {"gain_inertia": "diagonal"}):
        a = sim.run(make(st, sim, "sync", **opts), ref, progress=False, compiled=False)
        b = sim.run(make(st, sim, "sync", **opts), ref, progress=False, compiled=True)
        assert_same_run(a, b)


def test_numerical_estimator_update_compiled_same_run(prr):
    """A parameter set above SYMBOLIC_SOLVE (the masses and per-joint
    friction, 12 parameters) factorizes the information matrix numerically
    in the generated C (LDL) instead of the symbolic solve and inverse: the
    compiled loop closes the same run as the Python reference (LAPACK LU),
    1e-12 and θ̂ to 1e-12 as above (both factorizations backward stable on
    the symmetric positive-definite matrix; measured 2e-16 on τ)."""
    from prr_dyn.control.laws.adaptive import SYMBOLIC_SOLVE
    st, sim = setup_of(prr, "ch5-line")
    ref = st.reference.head(SAMPLES)
    py = make(st, sim, "as", friction="per_joint")
    assert py.pset.size > SYMBOLIC_SOLVE
    a = sim.run(py, ref, progress=False, compiled=False)
    comp = make(st, sim, "as", friction="per_joint")
    b = sim.run(comp, ref, progress=False, compiled=True)
    assert_same_run(a, b)
    ha, hb = py.history, comp.history
    scale = np.abs(ha["theta_hat"]).max(axis=0)          # friction entries start at 0
    assert np.abs(hb["theta_hat"] - ha["theta_hat"]).max(axis=0).max() <= 1e-12 * scale.max()
    np.testing.assert_allclose(hb["P_bound"], ha["P_bound"], rtol=1e-12)


def _one_full_body(prr, joint: int):
    """The 10 parameters of body ``joint`` (1-based) estimated, the rest fixed."""
    from prr_dyn.identification.parameters import ParameterSet, full_set
    full = full_set(prr)
    cols = np.arange(10 * (joint - 1), 10 * joint)
    fixed = full.pi_fixed + full.E[:, np.setdiff1d(np.arange(full.size), cols)] @ \
        full.nominal[np.setdiff1d(np.arange(full.size), cols)]
    return ParameterSet(tuple(full.names[c] for c in cols), tuple(full.units[c] for c in cols),
                        full.E[:, cols], fixed, full.nominal[cols])


def test_full_body_projection_runs_compiled(prr):
    """A-S estimating a full body's 10 parameters projects its pseudo-inertia
    onto the PSD cone by the fixed-operation Jacobi projection, the same
    CasADi function in the reference and the law: it has a law, and the law
    (on CasADi's VM, the compiled code's operations; no compile in the
    suite) closes the same run as the Python reference (1e-12, module
    docstring)."""
    st, sim = setup_of(prr, "ch5-line")
    ref = st.reference.head(40)
    pset = _one_full_body(prr, prr.model.njoints - 1)
    opts = {"parameter_set": pset, "theta0": pset.nominal}
    ctrl = make(st, sim, "as", **opts)
    assert law_for(ctrl) is not None and ctrl.estimator.projection.full_bodies
    a = sim.run(make(st, sim, "as", **opts), ref, progress=False, compiled=False)
    b = sim.run(LawController(ctrl), ref, progress=False, compiled=False)
    assert_same_run(a, b)


def test_projection_that_may_bisect_runs_in_python(prr):
    """A parameter that is neither a mass, a friction coefficient nor a full
    body (here one inertia entry of a body) can leave Θ after a clip: the
    reference bisects, which the compiled law does not express. It has no
    law (the reason named), ``Simulator.run`` takes the Python loop (bit for
    bit ``compiled=False``) and ``compiled=True`` is refused. The thesis's
    mass set has a law."""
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
    assert law_for(ctrl) is None and "may bisect" in unsupported(ctrl)
    assert law_for(make(st, sim, "as")) is not None
    a = sim.run(ctrl, ref, progress=False)
    b = sim.run(make(st, sim, "as", **opts), ref, progress=False, compiled=False)
    np.testing.assert_array_equal(a.tau_cmd, b.tau_cmd)
    with pytest.raises(InputValueError, match="may bisect"):
        sim.run(make(st, sim, "as", **opts), ref, progress=False, compiled=True)


def test_parameter_set_too_large_to_compile_runs_in_python(prr):
    """Above MAX_PARAMETERS the compiled estimator update is not built: the
    P-R-R's full set (90 parameters) has no law, the reason names the count."""
    from prr_dyn.control.laws import unsupported
    from prr_dyn.control.laws.adaptive import MAX_PARAMETERS
    from prr_dyn.identification.parameters import full_set
    st, sim = setup_of(prr, "ch5-line")
    pset = full_set(prr)
    assert pset.size > MAX_PARAMETERS
    ctrl = make(st, sim, "as", parameter_set=pset, theta0=pset.nominal)
    assert law_for(ctrl) is None and f"{pset.size} parameters" in unsupported(ctrl)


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


def test_nq_different_from_nv_has_no_law(prr):
    """The compiled laws and loop carry q as nv coordinates: a mechanism with
    nq != nv (a continuous joint on SO(2)) gets no law, with the reason."""
    import types

    from prr_dyn.control.laws import unsupported
    ctrl = PID.__new__(PID)                  # only the mechanism is consulted
    model = types.SimpleNamespace(nq=prr.model.nv + 1, nv=prr.model.nv)
    ctrl.context = types.SimpleNamespace(mech=types.SimpleNamespace(name="m", model=model))
    nv = prr.model.nv
    assert f"nq = {nv + 1} != nv = {nv}" in unsupported(ctrl) and spec_for(ctrl) is None


def test_loop_functions_are_hot():
    """The compiled loop's law and chunks are per-sample code: they compile
    with the per-sample flags (-O1 below the size limit), not -O0."""
    from prr_dyn.simulation.loop import CHUNKS
    from prr_dyn.symbolic.build import HOT
    assert {"law", *(f"chunk{K}" for K in CHUNKS)} <= HOT
