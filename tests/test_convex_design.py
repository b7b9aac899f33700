"""Synchronization error, sample loops, Youla combination, specifications
(Jensen) and the cs controller on ch6-step (thesis ch. 6): the continuous
design (a diagnostic) and the design on the 1 kHz loop that runs."""
import numpy as np
import pytest

from prr_dyn.control.convex import design, samples, specs, sync_error, youla
from prr_dyn.control.convex.statespace import DiscreteStateSpace, parallel
from prr_dyn.errors import InputValueError, SingularConfiguration
from prr_dyn.thesis import ch6_inputs, experiments, prr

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
    """The continuous (diagnostic) design."""
    return design.design(setup, discrete=False)


@pytest.fixture(scope="module")
def ddes(setup):
    """The design on the 1 kHz loop."""
    return design.design(setup)


@pytest.fixture(scope="module")
def cs_run(setup):
    """``prr-dyn run ch6-step --controller cs`` (the discrete design) with its summary."""
    from prr_dyn.simulation import runner
    run = runner.simulate("ch6-step", "cs", setup=setup)
    _ = run.summary                   # builds the specs block (sample runs, box runs)
    return run


# -- (6.11)-(6.19) --------------------------------------------------------------

def test_rho_from_inverse_kinematics_and_S(prr):
    geom = prr_module_geometry(prr)
    start, end = experiments.get("ch6-step").vertices[[0, -1]]
    rho = ch6_inputs.joint_travel(geom, start, end)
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
    ch = samples.Channels.of(a, N)
    blocks = [(ch.z_p, ch.w_tilde), (ch.z_p, ch.w_varsigma), (ch.z_delta, ch.w_tilde),
              (ch.z_delta, ch.w_varsigma)]
    worst = 0.0
    for A, B in zip(a.freqresp(OMEGA), b.freqresp(OMEGA), strict=True):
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


#: The same comparison on the 1 kHz loops: their states are badly scaled
#: (A ≈ I, inputs through Δt²/2 = 5e-7 against gains up to 2.3e4), and the
#: round-off of the 18-state realization, relative to the block, measured
#: 1.1e-9 at 0.1 rad/s with the default K₀ (1e-8 with K₀ = H1): 1e-8.
CL_TOL_D = 1e-8
#: Frequencies (rad/s) for the 1 kHz loops: 0.1 rad/s to just below Nyquist (π/Δt).
OMEGA_D = np.concatenate([np.logspace(-1, 3, 25), [2000.0, 3000.0, 3140.0]])


@pytest.mark.parametrize("seed", [None, 4])
def test_discrete_youla_closes_to_the_convex_combination(ddes, seed):
    """On the 1 kHz plant, the realized discrete K̄* closed by LFT equals
    Σλᵢ H̄ᵢ on the unit circle (same round-off tolerance as in continuous
    time), T* and the reading error's map included, and it is minimal; the
    controller runs it unchanged."""
    P = ddes.problem.plant(N)
    lam = ddes.lp.lam if seed is None else np.random.default_rng(seed).dirichlet(np.ones(3))
    comb = youla.combine(ddes.samples, lam, plant=P)
    assert isinstance(comb.K, DiscreteStateSpace) and comb.K.dt == 1e-3
    cl = samples.closed_loop(comb.K, N, P)
    assert cl.is_stable()
    ref = parallel([s.closed_loop(P) for s in ddes.samples], lam)
    worst = 0.0
    for A, B in zip(cl.freqresp(OMEGA_D), ref.freqresp(OMEGA_D), strict=True):
        for r, c in [(slice(0, 2 * N), slice(0, 2 * N)), (slice(2 * N, 3 * N), slice(0, 2 * N)),
                     (slice(0, 2 * N), slice(2 * N, 3 * N))]:          # … and the reading error
            worst = max(worst, np.linalg.norm(A[r, c] - B[r, c], 2) / np.linalg.norm(B[r, c], 2))
    assert worst <= CL_TOL_D
    assert comb.K.minreal().nx == comb.K.nx
    assert comb.discrete(1e-3) is comb.K
    with pytest.raises(InputValueError):
        comb.discrete(2e-3)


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


@pytest.mark.parametrize("kind", ["continuous", "discrete"])
def test_jensen_for_each_specification(des, ddes, kind):
    des = des if kind == "continuous" else ddes
    P = des.problem
    vals = [des.values[s.name] for s in des.samples]
    rng = np.random.default_rng(7)
    for lam in rng.dirichlet(np.ones(3), size=3):
        comb = youla.combine(des.samples, lam, plant=P.plant(N))
        v = P.evaluate(comb.closed_loop, N)
        for k in specs.SPEC_NAMES:
            rhs = sum(weight * x[k] for weight, x in zip(lam, vals, strict=True))
            assert v[k] <= rhs * (1 + JENSEN_RTOL), (k, lam, v[k], rhs)


@pytest.mark.parametrize("kind", ["continuous", "discrete"])
def test_design_reproduces_the_thesis_pattern(des, ddes, kind):
    """No sample meets all three specifications; the combination does, on
    the design's linear loop; λ is a convex combination with every sample used."""
    des = des if kind == "continuous" else ddes
    psi = des.problem.bounds           # the specifications' bounds ψ (6.13)-(6.19)
    for s in des.samples:
        v = des.values[s.name]         # evaluated on the loop closed with the sample
        assert not all(v[k] <= psi[k] for k in specs.SPEC_NAMES)
        assert any(v[k] <= psi[k] for k in specs.SPEC_NAMES)
    assert all(des.values["combination"][k] <= psi[k] for k in specs.SPEC_NAMES)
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
#: seeded). Measured 0.0138 mm with the discrete design (0.046 % of the 30 mm
#: step, the PPA of the run) and 0.0222 mm with the continuous diagnostic
#: design. 0.016 mm leaves about one encoder count (1.5 µm) for the noise
#: realization and is below what the continuous design reaches, so a
#: controller that ran the continuous matrices would fail it.
CS_MAX_ERROR_Y_MM = 0.016


def test_cs_runs_on_the_nonlinear_plant_and_reports_specs(cs_run):
    run = cs_run
    s = run.summary
    rep = s["specs"]
    assert rep["design"] == "discrete" and rep["other_design"]["design"] == "continuous"
    for r in (rep, rep["other_design"]):
        assert set(r["loops"]) == {"combination", "H1", "H2", "H3"}
        for loop in r["loops"].values():
            for kind in ("linear", "nonlinear"):
                for k in specs.SPEC_NAMES:
                    e = loop[kind][k]
                    assert set(e) == {"value", "bound", "met"} and np.isfinite(e["value"])
    # the controller runs the discrete design's K̄* itself (no discretization)
    assert run.controller.Kd is run.controller.design.combination.K
    assert max(run.result.closure_residual) <= 1e-10
    # the nonlinear loop stays near the reference (the step is 30 mm)
    assert s["max_abs_error_y_mm"] <= CS_MAX_ERROR_Y_MM, s["max_abs_error_y_mm"]


def test_discrete_design_meets_the_specifications_on_the_run(cs_run):
    """The thesis's claim on the 1 kHz nonlinear run of the discrete design:
    the combination meets PPA and ST on the run and R (its ‖T*‖∞ ≤ 1/M*; the
    run's plant is the model, M* is round-off, so R is judged on the design);
    every sample misses one on the run or the design (R); the continuous
    design's combination misses PPA on the run."""
    rep = cs_run.summary["specs"]
    psi = cs_run.controller.design.problem.bounds        # ψ of (6.13)-(6.19)

    def meets(entry, k):                                 # from the value, not the report's flag
        return entry[k]["value"] <= psi[k]
    c = rep["loops"]["combination"]
    assert meets(c["nonlinear"], "PPA") and meets(c["nonlinear"], "ST")
    assert meets(c["linear"], "R") and c["nonlinear"]["R"]["met"] is None
    for name in ("H1", "H2", "H3"):
        loop = rep["loops"][name]
        assert not (meets(loop["nonlinear"], "PPA") and meets(loop["nonlinear"], "ST")
                    and meets(loop["linear"], "R")), name
    assert not rep["other_design"]["loops"]["combination"]["nonlinear"]["PPA"]["met"]


def test_multimodel_lp_certifies_every_plant_on_the_linear_loop(ddes):
    """The discrete design's LP imposes PPA and ST on the loop of every test
    signal (nominal, 16 vertices, payload): the combination's own linear
    values (evaluated on the loop closed with K̄*, not from the LP) meet
    all three, and agree with the LP's loads to round-off of the
    simulation (1e-9 relative); no sample meets all three."""
    P = ddes.problem
    assert ddes.lp.feasible and P.robust == ("PPA", "ST") and len(P.cases) == 17
    v = ddes.values["combination"]
    for k in specs.SPEC_NAMES:
        assert v[k] <= P.bounds[k], k
    assert ddes.lp.values[0] == pytest.approx(v["PPA"] / P.ppa_bound, rel=1e-9)
    assert ddes.lp.values[2] == pytest.approx(v["R"] / P.r_bound, rel=1e-6)   # H∞ tol 1e-10, cut at the peak
    for s in ddes.samples:
        assert not all(ddes.values[s.name][k] <= P.bounds[k] for k in specs.SPEC_NAMES), s.name
    # Jensen's bound of (6.6) cannot certify PPA over the box with these samples
    assert ddes.Phi[0] @ ddes.lp.lam > P.ppa_bound


def test_discrete_design_with_the_encoder_share(ddes):
    """The discrete design's LP with the encoder at κ = 0.5 deviations
    (control/convex/noise.py): feasible, and the combination's own values
    (evaluated on the loop closed with K̄*, encoder share included) meet PPA
    and ST and equal the LP's loads to the simulation's round-off (1e-9
    relative); the share raises the combination's PPA over its noise-free
    value by at most that share. With one deviation (κ = 1) these samples
    are infeasible (docs/departures.md §6)."""
    import dataclasses

    from prr_dyn.control.convex import multimodel, noise
    from prr_dyn.simulation.config import SensorConfig
    P = dataclasses.replace(ddes.problem, encoder=noise.EncoderNoise.of(SensorConfig(), 0.5))
    loops = [s.closed_loop(P.plant(N)) for s in ddes.samples]
    errors = np.array([P.case_errors(cl, N) for cl in loops])
    T = [samples.T_star(cl, N).minreal() for cl in loops]
    res = multimodel.for_problem(P, errors, T, loops)
    assert res.feasible
    comb = youla.combine(ddes.samples, res.lam, plant=P.plant(N))
    v = P.evaluate(comb.closed_loop, N)
    assert v["PPA"] <= P.ppa_bound and v["ST"] <= P.band
    assert res.values[0] == pytest.approx(v["PPA"] / P.ppa_bound, rel=1e-9)
    assert res.values[1] == pytest.approx(v["ST"] / P.band, rel=1e-9)
    free = 100.0 * np.linalg.norm(P.case_errors(comb.closed_loop, N), axis=2).max() / P.translation
    assert 0 < v["encoder_share_m"] < 1e-6
    assert free < v["PPA"] <= free + 100.0 * v["encoder_share_m"] / P.translation * (1 + 1e-9)
    P1 = dataclasses.replace(P, encoder=dataclasses.replace(P.encoder, kappa=1.0))
    assert not multimodel.for_problem(P1, errors, T, loops).feasible


#: The run against the linear loop at a plant of the box: the linear loop
#: leaves out the encoder (1.5 µm counts, 0.75 µm noise, through K_d up to
#: 1200 1/s) and the second-order term (H_p⁻¹Ĥ − I)v of (6.49). Measured on
#: ch6-step: the run's PPA exceeds the linear one by at most 7.0 % (noise,
#: seed 0; noise-free ≤ 3.5 %, at the heaviest vertex), its ST by ≤ 1.2 µm.
#: Tolerances: 8 % on PPA, 2 µm (about one count plus the noise) on ST.
BOX_PPA_RTOL = 0.08
BOX_ST_ATOL = 2e-6


def test_combination_on_the_box_and_the_payload(cs_run, ddes):
    """At every vertex of the parameter box and with the payload the run of
    the combination is stable and meets ST; its PPA is the linear loop's
    (which meets PPA at every plant) to the tolerance above, and is met at
    the payload and every vertex with twice the datasheet drive inertia.
    (Measured: two vertices with half the inertia miss PPA by 0.0004 %, the
    encoder's share; docs/departures.md §6.)"""
    rob = cs_run.summary["specs"]["robustness"]
    P = ddes.problem
    assert list(rob) == list(P.cases)
    E = P.case_errors(ddes.combination.closed_loop, N)
    lin = dict(zip(P.signal_names, np.linalg.norm(E, axis=2), strict=True))
    after = P.t >= P.t_f + P.settle_after - 1e-12
    for name, r in rob.items():
        assert r["stable"] and r["ST"]["met"], name
        ppa_lin = 100.0 * lin[name].max() / P.translation
        assert ppa_lin <= P.ppa_bound, name
        assert r["PPA"]["value"] <= ppa_lin * (1 + BOX_PPA_RTOL), name
        assert r["ST"]["value"] <= lin[name][after].max() + BOX_ST_ATOL, name
        if name.endswith("; 2)") or name == "payload":
            assert r["PPA"]["met"], name


#: The 1 kHz linear loop omits the second-order terms of (6.49) and the
#: encoder (1.5 µm counts, 0.75 µm noise). The encoder's part of the run's
#: task error has the deviation σ of the report's ``encoder_sd_m``
#: (control/convex/noise.py; measured on ch6-step: 0.21-0.54 µm for every
#: loop but the discrete H3, 1.24 µm there, its K_d = 1200 1/s). Measured:
#: the run agrees with the linear loop to ≤ 2.3 % of PPA and 1.5 µm of ST
#: for every loop with σ ≤ 0.54 µm. Tolerances: 3 % relative on PPA, 2 µm
#: (≈ one count, ≈ 4σ) on ST. For a loop with σ > :data:`SD_HIGH_NOISE`
#: the encoder dominates: H3 measured 12.2 % (1.59 µm, 1.3σ) and 3.2 µm
#: (2.6σ), so 15 % and 4 µm (3.2σ: a maximum over the ~300 samples of the
#: ST window of a noise of deviation σ reaches about 3σ). The encoder's
#: share is not in the design (docs/departures.md §6, κ = 0), so
#: the linear prediction has no noise band to tighten this by.
SD_PPA_RTOL = 0.03
SD_ST_ATOL = 2e-6
SD_TOL_HIGH_NOISE = (0.15, 4e-6)
SD_HIGH_NOISE = 1e-6      # m, the encoder's deviation σ above which the loop is noise-dominated


def test_sampled_data_linear_loop_predicts_the_nonlinear_run(cs_run):
    """The 1 kHz linear loop predicts the run of either design's
    controllers: PPA to 3 % and ST to 2 µm (15 %, 4 µm for the loop whose
    encoder deviation exceeds 1 µm, the discrete H3 alone); for the continuous design the
    continuous linear loop predicts ST to 1 µm but not PPA, which the run
    raises by a transient common to every loop (+0.03 % measured)."""
    rep = cs_run.summary["specs"]
    for r in (rep, rep["other_design"]):
        for name, loop in r["loops"].items():
            sd, nl = loop["sampled_data"], loop["nonlinear"]
            high = sd["encoder_sd_m"] > SD_HIGH_NOISE
            rtol, atol = SD_TOL_HIGH_NOISE if high else (SD_PPA_RTOL, SD_ST_ATOL)
            assert sd["PPA"]["value"] == pytest.approx(nl["PPA"]["value"], rel=rtol), name
            assert abs(sd["ST"]["value"] - nl["ST"]["value"]) <= atol, name
    assert [k for k, v in rep["loops"].items() if v["sampled_data"]["encoder_sd_m"] > SD_HIGH_NOISE] \
        == ["H3"]
    for name, loop in rep["other_design"]["loops"].items():
        assert abs(loop["nonlinear"]["ST"]["value"] - loop["linear"]["ST"]["value"]) <= 1e-6, name
        assert loop["nonlinear"]["PPA"]["value"] > loop["linear"]["PPA"]["value"] + 0.02, name
    # the discrete design's linear loop is its sampled-data loop (nominal PPA;
    # the design's PPA is the worst over the box, at least the nominal one)
    d = cs_run.controller.design
    E = d.problem.case_errors(d.combination.closed_loop, N)
    nominal = 100.0 * np.linalg.norm(E[0], axis=1).max() / d.problem.translation
    c = rep["loops"]["combination"]
    assert nominal == pytest.approx(c["sampled_data"]["PPA"]["value"], rel=1e-9)
    for name, loop in rep["loops"].items():
        assert loop["linear"]["PPA"]["value"] >= loop["sampled_data"]["PPA"]["value"] * (1 - 1e-9), name


def test_sampled_data_needs_the_reference(des, ddes):
    import dataclasses
    with pytest.raises(InputValueError):          # a continuous loop on the 1 kHz problem
        ddes.problem.evaluate(des.samples[0].closed_loop(), N)
    P = dataclasses.replace(des.problem, extra={})
    Kd = des.combination.discrete(1e-3)
    with pytest.raises(InputValueError):
        specs.sampled_data_values(P, Kd, 0.28)
    with pytest.raises(InputValueError):
        specs.sampled_data_values(des.problem, Kd, 1.0)


def test_search_rule_picks_the_discrete_samples(ddes):
    """The rule of control/convex/search.py, re-run on a 3 × 3 corner of the
    discrete grid that holds the chosen samples, returns them (on the full
    grid the multi-model LP was solved for triples in decreasing order of
    the cut bound, not exhaustively: the chosen triple is the best found,
    control/convex/search.py), each meeting one specification and not all,
    with every λᵢ ≥ 5 %."""
    from prr_dyn.control.convex import search
    r = search.search_samples(ddes.problem, ddes.coupling, omegas=(30.0, 250.0, 300.0),
                              zetas=(0.5, 2.0, 3.0))
    assert r.samples == design.DISCRETE_SAMPLES
    assert np.all(r.lam >= search.LAMBDA_MIN) and r.slack > 0
    psi = np.array([ddes.problem.bounds[k] for k in specs.SPEC_NAMES])
    for _, w, z in r.samples:
        v = np.array(r.candidates[(w, z)])
        assert np.any(v <= psi) and not np.all(v <= psi)
    with pytest.raises(InputValueError):            # one candidate: no triple
        search.search_samples(ddes.problem, ddes.coupling, omegas=(250.0,), zetas=(0.5,))


def test_report_section_and_claim_rows(cs_run):
    """The report's ch. 6 section shows both designs and the box; the claims
    table gets the claim on the linear loop and on the run for each design,
    and says how the samples were chosen; :func:`ch6_report.claim_row` gives
    the discrete design's row, its run verdict the box runs' PPA and ST."""
    from prr_dyn.thesis import ch6_report
    md, rows = ch6_report.section(cs_run)
    text = "\n".join(md)
    assert "Design on the 1 kHz loop" in text and "Continuous design (diagnostic" in text
    assert "| payload |" in text and text.count("| vertex(") == 16
    # the verdict on the runs, from the runs' values and the design's bounds ψ
    # (not from the report's flags): PPA and ST on the nominal run and on every
    # run of the box and the payload
    psi = cs_run.controller.design.problem.bounds
    sp = cs_run.summary["specs"]
    runs = list(sp["robustness"].values()) + [sp["loops"]["combination"]["nonlinear"]]
    box_ok = all(r[k]["value"] <= psi[k] for r in runs for k in ("PPA", "ST"))
    verdict = {(r[1].split(":")[0], "run" in r[1].split(":")[1].split("(")[0]): r[2] for r in rows}
    assert verdict == {("C-S (discrete design)", False): True, ("C-S (discrete design)", True): box_ok,
                       ("C-S (continuous design)", False): True,
                       ("C-S (continuous design)", True): False}
    assert "search" in rows[0][1]
    row = ch6_report.claim_row(cs_run)
    assert set(row) == {"claim", "linear", "run", "numbers", "samples"}
    assert row["linear"] is True and row["run"] is box_ok and "search" in row["samples"]
