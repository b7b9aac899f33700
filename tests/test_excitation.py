"""Exciting trajectories (prr_dyn.identification.excitation): the Fourier
form at rest, the information matrix, the shipped design against the
hand-made multi-sine, and bad input. The design itself (~20 s CPU) is run
by scripts/design_excitation.py, not here."""
import numpy as np
import pytest

from prr_dyn.errors import InputValueError, SingularConfiguration, UnreachablePose
from prr_dyn.identification import excitation as ex
from prr_dyn.identification import excitation_design as exd
from prr_dyn.identification.parameters import thesis_set
from prr_dyn.model.friction import DriveFriction
from prr_dyn.thesis import experiments
from prr_dyn.thesis.experiments import DEG, MM

BOX = ((0.0, 0.0, 40 * DEG), (70 * MM, 70 * MM, 50 * DEG))
START = np.array([35 * MM, 35 * MM, 45 * DEG])


@pytest.fixture(scope="module")
def prr_ik(prr):
    return experiments.prr_inverse_kinematics(prr)


@pytest.fixture(scope="module")
def limits():
    return ex.Limits.of(experiments.get("ch5-quad"), lower=BOX[0], upper=BOX[1])


def _random(seed=1, K=4, periods=2):
    rng = np.random.default_rng(seed)
    return ex.FourierTrajectory.at_rest(START, 0.01 * rng.normal(size=(3, K - 1)),
                                        0.01 * rng.normal(size=(3, K - 1)), 0.8, periods)


def test_fourier_starts_and_ends_at_rest_at_the_pose():
    traj = _random()
    x, v, a = traj.evaluate(np.array([0.0, traj.period, traj.duration]))
    # sums of ~10 terms of size ~0.1 m/s (rad/s) and ~1 m/s²: round-off ~1e-15
    np.testing.assert_allclose(x, np.repeat(START[:, None], 3, axis=1), atol=1e-14)
    np.testing.assert_allclose(v, 0.0, atol=1e-14)
    np.testing.assert_allclose(a, 0.0, atol=1e-13)


def test_fourier_derivatives_are_consistent():
    traj = _random(seed=2)
    t, h = np.linspace(0.05, 1.5, 7), 1e-5
    x0, v0, a0 = traj.evaluate(t)
    xp, vp, _ = traj.evaluate(t + h)
    xm, vm, _ = traj.evaluate(t - h)
    # central differences: error ~ h² |x'''| ≈ 1e-10 · (ω_K)² |v| ≲ 1e-7, plus round-off ~1e-16/h
    np.testing.assert_allclose((xp - xm) / (2 * h), v0, atol=1e-7)
    np.testing.assert_allclose((vp - vm) / (2 * h), a0, atol=1e-6)


def test_fourier_not_at_rest_is_refused():
    traj = _random()
    a = traj.a.copy()
    a[0, 0] += 1e-3
    with pytest.raises(InputValueError, match="does not start at rest"):
        ex.FourierTrajectory(traj.start, a, traj.b, traj.period)
    with pytest.raises(InputValueError, match="period"):
        ex.FourierTrajectory(traj.start, traj.a, traj.b, -1.0)


def test_friction_columns_give_the_friction_force():
    f = DriveFriction.make(3, viscous=[8.0, 9.0, 10.0], coulomb=[20.0, 25.0, 30.0],
                           static=[30.0, 35.0, 40.0], stribeck_velocity=0.01, smoothing=1e-3)
    v = np.array([0.004, -0.02, 0.3])
    Yf = ex.friction_columns(v, f)
    # the same formula two ways: round-off of a 3-term sum of ≤ 40 N
    np.testing.assert_allclose(Yf @ f.coefficients.ravel(), f.force(v), rtol=0, atol=1e-13)
    assert np.count_nonzero(Yf[0, 3:]) == 0 and np.count_nonzero(Yf[1, :3]) == 0


def test_information_matches_an_independent_regressor(prr, prr_ik):
    """W of `information` = Σ (Y_θ s)ᵀ(Y_θ s) with Y from Pinocchio's
    computeJointTorqueRegressor on the constrained state (another code path)."""
    import pinocchio as pin
    pset = thesis_set(prr)
    ref = ex.exciting_reference(prr, periods=1, dt=5e-3, ik=prr_ik)
    fr = ex.declared_friction(prr)
    info = ex.information(prr, ref, pset, noise=2.0)
    s = ex.parameter_scale(prr, pset, fr)
    data = prr.model.createData()
    W = np.zeros_like(info.W)
    for k in range(len(ref)):
        st = prr.state(ref.q[k], ref.dq[k], ref.q_full[k])
        acc = st.T @ ref.ddq[k] + st.Tdot @ st.v_a
        Y = st.T.T @ pin.computeJointTorqueRegressor(prr.model, data, st.q, st.v, acc)
        Yt = np.hstack([pset.regressor(Y), ex.friction_columns(ref.dq[k], fr)]) * s
        W += Yt.T @ Yt
    # two regressor implementations agree to ~1e-12 relative; W entries span 1e-2..1e5
    np.testing.assert_allclose(info.W, W, rtol=1e-9, atol=1e-9 * np.abs(W).max())
    e = np.linalg.eigvalsh(W)
    assert info.lambda_min == pytest.approx(e[0], rel=1e-8)
    np.testing.assert_allclose(info.relative_std, 2.0 * np.sqrt(np.diag(np.linalg.inv(W))), rtol=1e-8)
    assert info.names[:3] == pset.names and info.names[3] == "slider_1.viscous"


def test_information_of_a_motion_without_velocity_is_singular(prr):
    from prr_dyn.reference.trajectory import constant_reference
    ref = constant_reference(prr, prr.neutral[prr.idx_a], 5)
    info = ex.information(prr, ref, thesis_set(prr))
    assert info.lambda_min == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.isinf(info.relative_std))


def test_shipped_design_excites_better_than_the_multisine(prr, prr_ik, limits):
    from prr_dyn.thesis.reproduce import excitation_reference
    pset = thesis_set(prr)
    designed = ex.exciting_reference(prr, dt=2e-3, ik=prr_ik)      # checks its limits
    multisine = excitation_reference(prr, dt=2e-3)
    assert len(designed) == len(multisine)
    a, b = ex.information(prr, designed, pset), ex.information(prr, multisine, pset)
    assert a.condition_number < b.condition_number
    assert a.lambda_min > b.lambda_min
    peaks = ex.check_reference(prr, designed, limits)
    assert peaks["v"] <= limits.v_max and peaks["omega"] <= limits.omega_max
    np.testing.assert_allclose(designed.x[[0, -1]], [START, START], atol=1e-12)
    np.testing.assert_allclose(designed.dx[[0, -1]], 0.0, atol=1e-12)


def test_limits_violated_are_named(prr, limits):
    from prr_dyn.thesis.reproduce import excitation_reference
    ref = excitation_reference(prr, duration=0.5, dt=2e-3)
    with pytest.raises(InputValueError, match="v_max"):
        ex.check_reference(prr, ref, limits, "multi-sine")
    loose = ex.Limits(10.0, 1e3, 10.0, 1e3, lower=(0.02, 0.0, 0.0), upper=(0.07, 0.07, 1.0))
    with pytest.raises(UnreachablePose, match="'x'.*leaves the box"):
        ex.check_reference(prr, ref, loose, "multi-sine")
    strict = ex.Limits(10.0, 1e3, 10.0, 1e3, min_conditioning=0.9)
    with pytest.raises(SingularConfiguration, match="σ_min/σ_max"):
        ex.check_reference(prr, ref, strict, "multi-sine")


def test_bad_limits_and_starts_are_refused(prr, limits):
    with pytest.raises(InputValueError, match="v_max"):
        ex.Limits(-0.1, 1.0, 1.0, 1.0)
    with pytest.raises(InputValueError, match="lower"):
        ex.Limits(0.1, 1.0, 1.0, 1.0, lower=(0, 0, 0))
    with pytest.raises(UnreachablePose, match="not inside the task box"):
        exd.design(prr, thesis_set(prr), limits, [0.1, 0.035, 45 * DEG])
    with pytest.raises(InputValueError, match="criterion"):
        exd.design(prr, thesis_set(prr), limits, START, criterion="d-optimal")


def test_inside_scales_an_iterate_into_the_limits(prr, limits):
    K, N, T = 4, 64, 1.0
    basis = ex.FourierTrajectory.basis(np.arange(N) * T / N, K, 2 * np.pi / T)
    rng = np.random.default_rng(3)
    af, bf = rng.normal(size=(3, K - 1)), rng.normal(size=(3, K - 1))    # m/s: far too fast
    af1, bf1 = exd._inside(prr, limits, START, basis, af, bf, 0.02)
    a, b = ex.FourierTrajectory.complete(af1, bf1)
    ang = np.array([False, False, True])
    v, w = exd._peaks(basis[1], a, b, ang)
    x = START[:, None] + a @ basis[0][0] + b @ basis[0][1]
    assert v <= limits.v_max and w <= limits.omega_max
    assert np.all(x >= np.array(BOX[0])[:, None]) and np.all(x <= np.array(BOX[1])[:, None])
    np.testing.assert_allclose(af1 / af, bf1 / bf)        # one common factor: same shape


def test_shipped_design_is_refused_on_another_mechanism(five_bar):
    with pytest.raises(InputValueError, match="shipped excitation design"):
        ex.exciting_reference(five_bar)


def test_power_mean_brackets_lambda_min():
    """The design's criterion: μ_q = exp(−log trace(W^−q)/q) with
    μ_q ≤ λ_min ≤ p^(1/q) μ_q, on matrices with eigenvalues over 6 decades."""
    import casadi as ca
    rng = np.random.default_rng(4)
    q = 2 ** exd.POWER_DOUBLINGS
    for p in (3, 12):
        U, _ = np.linalg.qr(rng.normal(size=(p, p)))
        lam = np.sort(10 ** rng.uniform(-3, 3, p))
        W = (U * lam) @ U.T
        mu = np.exp(-float(exd.log_power_trace(ca.DM(W), exd.POWER_DOUBLINGS)) / q)
        # the bounds are exact; 1e-9 covers the round-off of the solve (cond ≤ 1e6)
        assert mu <= lam[0] * (1 + 1e-9)
        assert lam[0] <= p ** (1 / q) * mu * (1 + 1e-9)
