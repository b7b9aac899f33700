"""Drive friction in the parameter sets, the regressors and the estimators
(prr_dyn.identification.friction, the A-S/adaptive laws, declared friction
fed forward by the model-based controllers)."""
from __future__ import annotations

import numpy as np
import pytest

import prr_dyn
from prr_dyn.control import base, registry
from prr_dyn.control.laws import law_for
from prr_dyn.errors import InputValueError
from prr_dyn.identification import parameters as P
from prr_dyn.identification.consistency import ConsistencyProjection
from prr_dyn.identification.friction import FrictionMap, friction_set
from prr_dyn.identification.regressor import FilteredRegressor
from prr_dyn.model.friction import DriveFriction
from prr_dyn.model.properties import sample_states
from prr_dyn.simulation.simulator import Simulator
from prr_dyn.symbolic import reduced
from prr_dyn.thesis import experiments

#: A laboratory-like drive friction of the P-R-R's three sliders (N s/m, N, m/s):
#: every coefficient different, so that a swapped column shows.
PRR_FRICTION = dict(viscous=[3.0, 4.5, 2.2], coulomb=[2.0, 1.5, 1.1], static=[2.6, 1.9, 1.7],
                    stribeck_velocity=0.02, smoothing=1e-3)


def lab_friction(n=3):
    return DriveFriction.make(n, **PRR_FRICTION)


def reference_friction(v, fr):
    """f(v) written out from its definition (independent of friction_basis)."""
    out = np.empty_like(v)
    for i, vi in enumerate(v):
        sign = np.tanh(vi / fr.smoothing[i])
        out[i] = fr.viscous[i] * vi + sign * (fr.coulomb[i] + (fr.static[i] - fr.coulomb[i])
                                              * np.exp(-(vi / fr.stribeck_velocity[i]) ** 2))
    return out


def test_regressor_with_friction_is_dynamics_plus_friction(prr):
    """Y_θ θ = H q̈ + C q̇ + G + f(q̇) at random states, for the Pinocchio
    regressor and the controllers' compiled Slotine-Li regressor (u = q̇,
    u̇ = q̈). Tolerance 1e-10 relative: the two sides are different float
    evaluations of the same dynamics (regressor × π against H, C, G from
    CRBA and the Christoffel C, both through T = ∂q/∂q_a), agreeing to
    round-off (measured 5e-16; 5e-14 through the compiled regressor, whose
    closure is solved anew to the Newton tolerance) amplified by the ~1e2
    spread of the terms' sizes (kg m² inertias against 50 N forces); a friction column in the
    wrong place or at the wrong velocity is an O(1) error."""
    import pinocchio as pin
    fr = lab_friction()
    pset = P.thesis_set(prr) + friction_set(prr, friction=fr)
    theta = pset.nominal
    np.testing.assert_array_equal(pset.friction_coefficients(theta), fr.coefficients)
    st, sim = _setup(prr)
    model = base.ControllerModel(prr, np.zeros(prr.n), resources=sim.res)
    data = prr.model.createData()
    states, _ = sample_states(prr, 8, seed=11)
    rng = np.random.default_rng(5)
    for s in states:
        qdd = rng.normal(size=prr.n) * 5.0
        expected = s.H @ qdd + s.C @ s.v_a + s.G + reference_friction(s.v_a, fr)
        Ypi = s.T.T @ pin.computeJointTorqueRegressor(prr.model, data, s.q, s.v, s.T @ qdd + s.Tdot @ s.v_a)
        got = pset.regressor(Ypi, s.v_a) @ theta + pset.fixed_torque(Ypi)
        scale = np.abs(expected).max()
        assert np.abs(got - expected).max() <= 1e-10 * scale
        Ysl = np.array(model.slotine_li(s.q_a, s.v_a, s.v_a, qdd))
        got_sl = pset.regressor(Ysl, s.v_a) @ theta + pset.fixed_torque(Ysl)
        assert np.abs(got_sl - expected).max() <= 1e-10 * scale


@pytest.mark.parametrize("shared", [False, True])
def test_identify_recovers_friction(prr, shared):
    """Noise-free torques of a plant with drive friction: least squares on
    the stacked regressor with friction columns recovers masses and b, F_c,
    F_s. Tolerance 1e-8 relative: the solve's round-off, ~1e-16 × the
    condition number of Y_θ (measured ~1e3), with margin."""
    fr = lab_friction() if not shared else DriveFriction.make(3, 3.0, 2.0, 2.6, 0.02, 1e-3)
    pset = P.thesis_set(prr) + friction_set(prr, shared=shared, friction=fr)
    W, tau = P.stacked_regressor(prr, n_states=40, seed=3, friction=fr)
    V = P.stacked_velocities(prr, n_states=40, seed=3)
    ident = P.identify(pset, W, tau, v=V)
    true = pset.nominal
    assert np.abs(ident.theta - true).max() <= 1e-8 * np.abs(true).max()
    assert ident.condition_number < 1e4
    # without the friction columns the same data are not explained
    wrong = P.identify(P.thesis_set(prr), W, tau)
    assert wrong.residual_rms > 1e3 * max(ident.residual_rms, 1e-12)


def test_friction_set_names_units_and_combination(prr):
    fs = friction_set(prr)
    assert fs.names[:3] == ("b_slider_1", "Fc_slider_1", "Fs_slider_1") and fs.size == 9
    assert fs.units[:3] == ("N s/m", "N", "N")
    declared = getattr(prr, "drive_friction", None)
    expect = np.zeros(9) if declared is None else declared.coefficients.ravel()
    np.testing.assert_array_equal(fs.nominal, expect)
    assert not np.any(fs.E) and not np.any(fs.pi_fixed)            # additive
    both = P.thesis_set(prr) + fs
    assert both.friction.F.shape == (9, 12) and not np.any(both.friction.F[:, :3])
    np.testing.assert_array_equal(both.pi(both.nominal), P.thesis_set(prr).pi(both.nominal[:3]))
    sh = friction_set(prr, shared=True)
    assert sh.names == ("b", "Fc", "Fs")
    np.testing.assert_array_equal(sh.friction.F, np.tile(np.eye(3), (3, 1)))
    five = prr_dyn.load("five_bar")
    assert friction_set(five).units[:3] == ("N m s/rad", "N m", "N m")


def test_friction_set_terms(prr):
    """``terms`` keeps the chosen columns of the basis in (b, F_c, F_s) order;
    ``"declared"`` those the friction declares: the P-R-R's URDF declares
    viscous damping only, the lab friction all three."""
    d = friction_set(prr, terms="declared")
    assert d.names == ("b_slider_1", "b_slider_2", "b_slider_3") and d.units == ("N s/m",) * 3
    np.testing.assert_array_equal(d.friction.F, np.eye(9)[:, [0, 3, 6]])
    np.testing.assert_array_equal(d.nominal, prr.drive_friction.viscous)
    vs = friction_set(prr, friction=lab_friction(), terms=("static", "viscous"))
    assert vs.names[:2] == ("b_slider_1", "Fs_slider_1") and vs.size == 6
    np.testing.assert_array_equal(vs.friction.F, np.eye(9)[:, [0, 2, 3, 5, 6, 8]])
    assert friction_set(prr, friction=lab_friction(), terms="declared").names == friction_set(prr).names
    assert friction_set(prr, shared=True, terms="declared").names == ("b",)
    for bad in (("dry",), (), "sticky"):
        with pytest.raises(InputValueError, match="terms must be"):
            friction_set(prr, terms=bad)
    with pytest.raises(InputValueError, match="declares no term"):
        friction_set(prr, friction=DriveFriction.none(3), terms="declared")


def test_friction_bad_input(prr):
    bad = DriveFriction(np.array([1.0, -0.5, 1.0]), np.zeros(3), np.zeros(3), np.full(3, 0.01),
                        np.full(3, 1e-3))                   # built without make(): unchecked
    with pytest.raises(InputValueError, match="viscous of slider_2 is -0.5"):
        friction_set(prr, friction=bad)
    with pytest.raises(InputValueError, match="cannot be shared"):
        friction_set(prr, shared=True, friction=lab_friction())
    with pytest.raises(InputValueError, match="DriveFriction"):
        friction_set(prr, friction={"viscous": 1.0})
    pset = P.thesis_set(prr) + friction_set(prr)
    with pytest.raises(InputValueError, match="needs the actuated velocities"):
        pset.regressor(np.zeros((3, pset.E.shape[0])))
    with pytest.raises(InputValueError, match="NaN"):
        pset.regressor(np.zeros((3, pset.E.shape[0])), [np.nan, 0, 0])
    with pytest.raises(InputValueError, match="Stribeck"):
        FrictionMap.make(np.eye(9), 0.01, 1e-3).hstack(FrictionMap.make(np.eye(9), 0.5, 1e-3))
    with pytest.raises(InputValueError, match="> 0"):
        FrictionMap.make(np.eye(9), 0.0, 1e-3)


def test_projection_clips_friction_at_zero(prr):
    """The consistency projection acts on the inertial part as before and
    clips friction coefficients at 0; a negative friction is not consistent."""
    pset = P.thesis_set(prr) + friction_set(prr, friction=lab_friction())
    proj = ConsistencyProjection(pset)
    np.testing.assert_array_equal(proj.friction_columns, np.arange(3, 12))
    th = pset.nominal.copy()
    th[[1, 4, 9]] = -0.3
    out = proj(th, pset.nominal)
    assert out[1] == 0.0 and out[4] == 0.0 and out[9] == 0.0
    np.testing.assert_array_equal(np.delete(out, [1, 4, 9]), np.delete(th, [1, 4, 9]))
    assert not proj.check(th) and proj.check(out)


def _run_filter(mech, pset, theta, fr, dt):
    """max |W θ − τ_f| / max |τ_f| along a smooth motion, τ with friction."""
    F = reduced.reduced_functions(mech)
    q0 = mech.neutral[mech.idx_a]
    A, w, ph = np.array([0.15, 0.1]), np.array([2 * np.pi * 1.5, 2 * np.pi * 2.0]), np.array([0.3, 1.1])
    filt = FilteredRegressor(20.0, dt)
    err = scale = 0.0
    q_prev = None
    for t in np.arange(0.0, 0.4 + dt / 2, dt):
        q_a, v_a, a_a = q0 + A * np.sin(w * t + ph), A * w * np.cos(w * t + ph), -A * w ** 2 * np.sin(w * t + ph)
        s = mech.state(q_a, v_a, q_guess=q_prev)
        q_prev = s.q
        tau = prr_dyn.inverse_dynamics(s, a_a) + reference_friction(v_a, fr)
        Yp = np.array(F.Y_momentum(s.q, v_a)) @ pset.E               # no friction in H q̇
        Yb = pset.regressor(np.array(F.Y_momentum_bias(s.q, v_a)), v_a)   # Y_b E + Φ(q̇) F
        W, tau_f = filt.update(Yp, Yb, tau)
        err, scale = max(err, np.abs(W @ theta - tau_f).max()), max(scale, np.abs(tau_f).max())
    return err / scale


def test_filtered_prediction_with_friction_is_second_order():
    """Friction is algebraic in q̇: τ = d/dt(H q̇) − Cᵀq̇ + G + Φ(q̇) F θ, so its
    columns are filtered with the bias part, W = λ(Y_p − F[Y_p]) + F[Y_b + Φ F].
    Checked numerically: W θ = τ_f to O(Δt²) (order 2 ± 0.3 between 2 ms
    and 1 ms, the Tustin rule's), below 1e-5 of τ_f at 1 kHz, on the
    five-bar with friction. The smoothing ε = 0.05 rad/s keeps tanh(v/ε)
    smooth on the sample scale as the velocity reverses (the O(Δt²) claim
    is for smooth signals)."""
    mech = prr_dyn.load("five_bar")
    mech.backend = "pinocchio"
    fr = DriveFriction.make(2, viscous=[0.3, 0.2], coulomb=[0.4, 0.25], static=[0.6, 0.3],
                            stribeck_velocity=0.1, smoothing=0.05)
    pset = P.full_set(mech) + friction_set(mech, friction=fr)
    theta = pset.nominal
    e2, e1 = _run_filter(mech, pset, theta, fr, 2e-3), _run_filter(mech, pset, theta, fr, 1e-3)
    order = np.log2(e2 / e1)
    assert 1.7 <= order <= 2.3, (e2, e1, order)
    assert e1 <= 1e-5
    # friction left out of the bias part breaks the identity by O(1)
    pm = P.full_set(mech)
    assert _run_filter(mech, pm, theta[:pm.size], fr, 1e-3) > 1e-2


# --------------------------------------------------------------------------
# the controllers
# --------------------------------------------------------------------------

_SETUP = {}


def _setup(prr, name="ch5-line"):
    if name not in _SETUP:
        st = experiments.setup(name, mech=prr)
        _SETUP[name] = (st, Simulator(prr, st.plant, dt=st.dt))
    return _SETUP[name]




def _make(st, sim, name, **options):
    model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
    ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, st.experiment,
                                 st.reference)
    return registry.make(name, ctx, **options)


@pytest.mark.parametrize("name,options", [
    ("as", {"friction": "per_joint"}), ("adaptive", {"friction": "shared"}),
    ("sync", {"friction_feedforward": "lab"}), ("ct", {"friction_feedforward": "lab"})])
def test_law_with_friction_acts(prr, name, options):
    """The laws with friction columns (estimated) or declared friction (fed
    forward), 200 samples of ch5-quad: the friction entries of θ̂ adapt
    (A-S: 3 masses + 9 per-joint coefficients; adaptive: 3 + 3 shared), or
    the fed-forward force changes the command by more than 0.5 N (the
    declared lab friction is tens of N while the sliders move)."""
    st, sim = _setup(prr)
    if options.get("friction_feedforward") == "lab":
        options = {"friction_feedforward": lab_friction()}
    ref = st.reference.head(200)
    py = _make(st, sim, name, **options)
    a = sim.run(py, ref, progress=False, compiled=False)
    if name in ("as", "adaptive"):
        g = py.pset.size
        assert g == (12 if name == "as" else 6) and py.pset.has_friction
        assert np.any(py.estimator.theta[3:] != py.estimator.theta0[3:])     # friction adapted
    else:
        plain = sim.run(_make(st, sim, name), ref, progress=False, compiled=False)
        assert np.abs(plain.tau_cmd - a.tau_cmd).max() > 0.5          # the feed-forward acts (N)


def test_as_friction_none_is_the_mass_only_law(prr):
    """friction=None is today's law: no friction columns, the same law
    structure key; and a set with friction columns held at 0 (adapt=False,
    θ̂ friction = 0) gives the mass-only set's force to round-off (1e-14
    relative: Y θ with zero extra columns, a longer dot product)."""
    st, sim = _setup(prr)
    ref = st.reference.head(60)
    plain = _make(st, sim, "as")
    explicit = _make(st, sim, "as", friction=None)
    assert not plain.pset.has_friction and plain._fmap is None
    assert law_for(plain).key == law_for(explicit).key
    a = sim.run(plain, ref, progress=False, compiled=False)
    b = sim.run(explicit, ref, progress=False, compiled=False)
    np.testing.assert_array_equal(a.tau_cmd, b.tau_cmd)
    frozen = _make(st, sim, "as", adapt=False)
    th0 = np.concatenate([frozen.estimator.theta0, np.zeros(9)])
    zero_f = _make(st, sim, "as", adapt=False, friction="per_joint", theta0=th0)
    c = sim.run(frozen, ref, progress=False, compiled=False)
    d = sim.run(zero_f, ref, progress=False, compiled=False)
    assert np.abs(c.tau_cmd - d.tau_cmd).max() <= 1e-14 * np.abs(c.tau_cmd).max()


def test_controller_friction_options_bad_input(prr):
    st, sim = _setup(prr)
    with pytest.raises(InputValueError, match="friction must be one of"):
        _make(st, sim, "as", friction="viscous")
    with pytest.raises(InputValueError, match="choose one"):
        _make(st, sim, "as", friction="per_joint", friction_feedforward=lab_friction())
    with pytest.raises(InputValueError, match="already has friction"):
        _make(st, sim, "as", friction="shared",
              parameter_set=P.thesis_set(prr) + friction_set(prr), theta0=np.zeros(12) + 1.0)
    with pytest.raises(InputValueError, match="friction_feedforward must be"):
        _make(st, sim, "ct", friction_feedforward="yes")
    with pytest.raises(InputValueError, match="2 drives"):
        _make(st, sim, "sync", friction_feedforward=DriveFriction.make(2))
    th0 = np.concatenate([_make(st, sim, "as").estimator.theta0, -np.ones(9)])
    with pytest.raises(InputValueError, match="not physically consistent"):
        _make(st, sim, "as", friction="per_joint", theta0=th0)
    if getattr(prr, "drive_friction", None) is None:
        with pytest.raises(InputValueError, match="declares no drive friction"):
            _make(st, sim, "ct", friction_feedforward=True)
