"""Synchronization error, sample loops, Youla combination, specifications
(Jensen) and the cs controller on ch6-step (thesis ch. 6)."""
import numpy as np
import pytest

from prr_dyn.thesis import experiments
from prr_dyn.thesis import prr
from prr_dyn.control.convex import design, samples, specs, sync_error, youla
from prr_dyn.control.convex.statespace import parallel
from prr_dyn.errors import InputValueError, SingularConfiguration

N = 3
#: Frequencies (rad/s) at which closed loops are compared: 0.1 to 10⁴,
#: across the loops' bandwidths (40-100 rad/s).
OMEGA = np.logspace(-1, 4, 31)
#: Closed-loop maps formed from the realized controller must equal Σλᵢ H̄ᵢ to
#: this relative accuracy (per block and frequency, relative to the block's
#: norm there): the realization is exact, so only round-off remains; with
#: gains ~1e4 and a 12-state minimal controller it is ~1e-12.
CL_TOL = 1e-9


@pytest.fixture(scope="module")
def setup():
    return experiments.setup("ch6-step")


@pytest.fixture(scope="module")
def des(setup):
    return design.design(setup)


# -- (6.11)-(6.19) --------------------------------------------------------------

def test_rho_from_inverse_kinematics_and_S(prr):
    geom = prr_module_geometry(prr)
    start, end = experiments.get("ch6-step").vertices[[0, -1]]
    rho = sync_error.joint_travel(geom, start, end)
    # the 270° guide moves by exactly −30 mm under a 30 mm y-translation
    assert rho[1] == pytest.approx(-0.03, abs=1e-12)
    S = sync_error.synchronization_matrix(rho)
    assert np.allclose(S @ rho, 0, atol=1e-12)           # S is singular, S ρ = 0
    assert np.linalg.matrix_rank(S) == 2
    M = sync_error.coupling_matrix(S, sync_error.SIGMA_THESIS)
    assert np.linalg.cond(M) < 1.2
    e = np.array([1e-4, -2e-4, 3e-5])
    assert np.allclose(sync_error.coupling_error(S, 2e-4, e), e + 2e-4 * (S @ e))
    # (6.15) row 1 as printed
    assert sync_error.synchronization_error(S, e)[0] == pytest.approx(
        2 * e[0] / rho[0] - e[1] / rho[1] - e[2] / rho[2])


def prr_module_geometry(mech):
    return prr.geometry(mech)


def test_sync_error_bad_input():
    with pytest.raises(InputValueError):
        sync_error.synchronization_matrix([0.01, 0.0, 0.02])    # a joint that does not move
    S = sync_error.synchronization_matrix([0.0096, -0.03, 0.0077])
    with pytest.raises(SingularConfiguration):
        sync_error.coupling_matrix(S, 0.2)                    # "0.2" read as metres
    with pytest.raises(InputValueError):
        sync_error.coupling_matrix(S, -1e-4)


# -- sample loops -------------------------------------------------------------------

def test_sample_loops_negative_feedback_and_exact_tracking(des):
    for s in des.samples:
        cl = s.closed_loop()
        assert cl.is_stable()
        H = samples.thesis_H(cl, N)
        Np = samples.plant_yu(N)
        for w in (0.3, 30.0, 300.0):
            Hw, Nw = H(1j * w), Np(1j * w)
            # consistent reference g = N r: p = g (the feedforward of (6.21))
            p = Hw[:, :2 * N] @ Nw + Hw[:, 2 * N:]
            assert np.allclose(p, Nw, rtol=1e-10, atol=1e-14 * np.abs(Nw).max())
        # T*(0) = −I (integral action of the double integrator): T*(jω) + I
        # = O(ω²/k_p) ≤ (1e-6)²/3600 here, below the round-off (~1e-15) of
        # evaluating the 12-state loop; measured ≤ 4.4e-16, bound 1e-12
        T = samples.T_star(cl, N)
        assert np.abs(T(1e-6j) + np.eye(N)).max() <= 1e-12


def test_positive_feedback_as_printed_is_unstable(des):
    s = des.samples[0]
    cl = samples.closed_loop(samples.StateSpace.static(+s.gain), N)
    assert not cl.is_stable()


# -- Youla combination ------------------------------------------------------------------

def _blocks_close(a, b):
    ch = samples.Channels(N)
    blocks = [(ch.z_p, ch.w_tilde), (ch.z_p, ch.w_varsigma), (ch.z_delta, ch.w_tilde),
              (ch.z_delta, ch.w_varsigma)]
    worst = 0.0
    for w in OMEGA:
        A, B = a(1j * w), b(1j * w)
        for r, c in blocks:
            nb = np.linalg.norm(B[r, c], 2)
            if nb > 0:
                worst = max(worst, np.linalg.norm(A[r, c] - B[r, c], 2) / nb)
    return worst


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_realized_controller_closes_to_the_convex_combination(des, seed):
    lam = des.lp.lam if seed is None else np.random.default_rng(seed).dirichlet(np.ones(3))
    comb = youla.combine(des.samples, lam)
    # the closed loop formed from plant and realized controller (LFT), not by summing
    cl = samples.closed_loop(comb.K, N)
    assert cl.is_stable()
    ref = parallel([s.closed_loop() for s in des.samples], lam)
    assert _blocks_close(cl, ref) <= CL_TOL
    # T* included explicitly
    T, Tref = samples.T_star(cl, N), samples.T_star(ref, N)
    for w in OMEGA:
        assert np.linalg.norm(T(1j * w) - Tref(1j * w), 2) <= CL_TOL * np.linalg.norm(Tref(1j * w), 2)
    # minimal: a second reduction removes nothing
    assert comb.K.minreal().nx == comb.K.nx


def test_discrete_controller_is_tustin(des):
    K = des.combination.K
    Kd = des.combination.discrete(1e-3)
    assert np.all(np.abs(np.linalg.eigvals(Kd.A)) < 1)
    for w in (1.0, 50.0, 500.0):
        z = np.exp(1j * w * 1e-3)
        wc = 2 / 1e-3 * np.tan(w * 1e-3 / 2)
        assert np.allclose(Kd(z), K(1j * wc), rtol=1e-9, atol=1e-9 * np.abs(K(1j * wc)).max())


# -- specifications ---------------------------------------------------------------------

#: Jensen must hold up to round-off: PPA and ST come from the same exact
#: discretization (linear in the loop), R from an H∞ norm certified to 2e-10.
JENSEN_RTOL = 1e-8


def test_jensen_for_each_specification(des):
    P = des.problem
    vals = [des.values[s.name] for s in des.samples]
    rng = np.random.default_rng(7)
    for lam in rng.dirichlet(np.ones(3), size=4):
        comb = youla.combine(des.samples, lam)
        v = P.evaluate(comb.closed_loop, N)
        for k in specs.SPEC_NAMES:
            rhs = sum(l * x[k] for l, x in zip(lam, vals))
            assert v[k] <= rhs * (1 + JENSEN_RTOL), (k, lam, v[k], rhs)


def test_design_reproduces_the_thesis_pattern(des):
    """No sample meets all three specifications; the combination does, on
    the linear loop; λ is a convex combination with every sample used."""
    t = des.table()
    for s in des.samples:
        assert not all(t[s.name][k]["met"] for k in specs.SPEC_NAMES)
        assert any(t[s.name][k]["met"] for k in specs.SPEC_NAMES)
    assert all(t["combination"][k]["met"] for k in specs.SPEC_NAMES)
    assert des.lp.feasible and np.all(des.lp.lam > 0)
    # the combination's values are at most the LP's guarantee Φλ (Jensen)
    for i, k in enumerate(specs.SPEC_NAMES):
        assert des.values["combination"][k] <= (des.Phi @ des.lp.lam)[i] * (1 + JENSEN_RTOL)


def test_mismatch_bound(setup):
    mb = specs.mismatch_bound(setup.mech)
    assert 0 < mb.L < 1 < mb.U and mb.M_star == pytest.approx(max(1 - mb.L, mb.U - 1))
    # a box that is only the nominal point: H_p = Ĥ, M* = 0 (round-off)
    from prr_dyn.identification.parameters import thesis_set
    th = thesis_set(setup.mech).nominal
    box = specs.ParameterBox(*[(v, v) for v in th], armature_factor=(1.0, 1.0))
    assert specs.mismatch_bound(setup.mech, box, poses=specs.workspace_poses(2, 1)).M_star < 1e-12
    with pytest.raises(InputValueError):
        specs.ParameterBox(m_platform=(5.0, 4.0))


# -- the cs controller on the nonlinear plant ---------------------------------------------------

#: Max |y error| (mm) of the cs run on ch6-step (default plant and sensors,
#: seeded). Measured 0.0222 mm: the transient of the step's first 2 ms
#: acceleration pulse, before the feedback acts (0.074 % of the 30 mm step,
#: the PPA of the nonlinear run; the sampled-data linear loop predicts
#: 0.0223 mm). 0.025 mm leaves two encoder counts (1.5 µm each) for the
#: noise realization and is below what the combination's worst samples
#: reach alone (H1: 0.0271 mm, H2: 0.0273 mm, same run).
CS_MAX_ERROR_Y_MM = 0.025


def test_cs_runs_on_the_nonlinear_plant_and_reports_specs(setup):
    from prr_dyn.simulation import runner
    run = runner.simulate("ch6-step", "cs", setup=setup)
    s = run.summary
    rep = s["specs"]
    assert set(rep["loops"]) == {"combination", "H1", "H2", "H3"}
    for loop in rep["loops"].values():
        for kind in ("linear", "nonlinear"):
            for k in specs.SPEC_NAMES:
                e = loop[kind][k]
                assert set(e) == {"value", "bound", "met"} and np.isfinite(e["value"])
    assert max(run.result.closure_residual) <= 1e-10
    # the nonlinear loop stays near the reference (the step is 30 mm)
    assert s["max_abs_error_y_mm"] <= CS_MAX_ERROR_Y_MM, s["max_abs_error_y_mm"]


#: The sampled-data linear loop omits only the second-order terms of (6.49)
#: and the encoder (1.5 µm counts, 0.75 µm noise): measured on ch6-step it
#: agrees with the nonlinear run to ≤ 0.05 % of the PPA value and ≤ 0.8 µm
#: in ST. Tolerances: 2 % relative on PPA, 2 µm (≈ one count) on ST.
SD_PPA_RTOL = 0.02
SD_ST_ATOL = 2e-6


def test_sampled_data_linear_loop_predicts_the_nonlinear_run(setup):
    """The sampled-data linear model predicts the 1 kHz run: PPA to 2 %
    relative (measured ≤ 0.7 %) and ST to 2 µm (about one encoder count;
    measured ≤ 0.3 µm). The continuous linear loop predicts ST to 1 µm
    (measured ≤ 0.6 µm) but not PPA, which the run raises by a transient
    common to every loop (the first 2 ms acceleration pulse, before feedback
    acts: +0.03 % measured)."""
    from prr_dyn.simulation import runner
    run = runner.simulate("ch6-step", "cs", setup=setup)
    loops = run.summary["specs"]["loops"]
    for name, loop in loops.items():
        sd, nl = loop["sampled_data"], loop["nonlinear"]
        assert sd["PPA"]["value"] == pytest.approx(nl["PPA"]["value"], rel=SD_PPA_RTOL), name
        assert abs(sd["ST"]["value"] - nl["ST"]["value"]) <= SD_ST_ATOL, name
        assert abs(nl["ST"]["value"] - loop["linear"]["ST"]["value"]) <= 1e-6, name


def test_sampled_data_needs_the_reference(des):
    import dataclasses
    P = dataclasses.replace(des.problem, extra={})
    Kd = des.combination.discrete(1e-3)
    with pytest.raises(InputValueError):
        specs.sampled_data_values(P, Kd, 0.28)
    with pytest.raises(InputValueError):
        specs.sampled_data_values(des.problem, Kd, 1.0)
