"""Parameter sets, base parameters and identification (prr_dyn.identification.parameters)."""
import numpy as np
import pytest

import prr_dyn
from prr_dyn.errors import InputValueError
from prr_dyn.identification import parameters as P

FIVE_BAR_GROUPS = {"m_proximal": ("proximal_1", "proximal_2"), "m_distal": ("distal_1", "distal_2")}


@pytest.fixture(scope="module")
def five_bar_samples():
    mech = prr_dyn.load("five_bar")
    W, tau = P.stacked_regressor(mech, n_states=40, seed=3)
    return mech, W, tau


@pytest.fixture(scope="module")
def prr_samples():
    mech = prr_dyn.load("prr")
    W, tau = P.stacked_regressor(mech, n_states=40, seed=3)
    return mech, W, tau


def _pi0(mech):
    return np.concatenate([mech.model.inertias[j].toDynamicParameters()
                           for j in range(1, mech.model.njoints)])


def test_full_set_is_identity(five_bar_samples):
    mech, W, tau = five_bar_samples
    full = P.full_set(mech)
    assert full.size == 10 * (mech.model.njoints - 1)
    assert full.names[0] == "proximal_1.m" and full.units[4] == "kg m^2"
    np.testing.assert_array_equal(full.pi(full.nominal), _pi0(mech))
    # Y π reproduces inverse dynamics: float64 round-off of an O(40)-term dot product
    assert np.linalg.norm(W @ full.pi(full.nominal) - tau) <= 1e-12 * np.linalg.norm(tau)


def test_link_inertias_add_up_to_the_bodies(five_bar_samples):
    """Per-link inertias from the URDF, moved into the joint frame, sum to
    Pinocchio's merged body inertias (tip links are massless here)."""
    mech, _, _ = five_bar_samples
    model = mech.model
    sums = {j: np.zeros(10) for j in range(1, model.njoints)}
    for f in model.frames:
        if f.type.name == "BODY" and f.parentJoint > 0:
            j, inertia = P.link_inertia(mech, f.name)
            sums[j] += inertia.toDynamicParameters()
    for j, s in sums.items():
        np.testing.assert_allclose(s, model.inertias[j].toDynamicParameters(), rtol=0, atol=1e-15)


def test_mass_set_nominal_reproduces_model(five_bar_samples):
    mech, _, _ = five_bar_samples
    ps = P.mass_set(mech, FIVE_BAR_GROUPS)
    assert ps.names == ("m_proximal", "m_distal") and ps.units == ("kg", "kg")
    np.testing.assert_allclose(ps.nominal, [0.2, 0.15])
    # E θ + π_fixed with θ nominal: one product and one sum per entry, ≤ 1 ulp
    np.testing.assert_allclose(ps.pi(ps.nominal), _pi0(mech), rtol=0, atol=1e-17)


def _dynamics_torque(with_masses, name, masses, payload=None):
    """(W, τ) at the states of the fixtures (n_states=40, seed=3), with τ from
    the inverse dynamics (State, Pinocchio RNEA) of the built-in ``name`` whose
    URDF carries the given link masses and payload, not from W."""
    mech = with_masses(name, masses, payload)
    return P.stacked_regressor(mech, n_states=40, seed=3)


def test_exact_recovery_mass_set_with_payload(five_bar_samples, with_masses):
    """θ̂ = θ from noiseless torques of a five-bar whose URDF holds the masses
    θ and a 0.05 kg point payload on distal_1 (τ from its RNEA, W from the
    nominal model): a wrong regressor, E or π_fixed cannot cancel out. Least
    squares loses ≲ κ·eps (κ ≲ 1e3 here), plus the round-off of the two
    dynamics paths (~1e-15 relative), so 1e-10 relative leaves ~1e3."""
    mech, W, _ = five_bar_samples
    pset = P.mass_set(mech, FIVE_BAR_GROUPS) + P.payload_set(mech, "distal_1", [0.16, 0, 0],
                                                             mass=0.05)
    assert pset.names == ("m_proximal", "m_distal", "m_payload")
    theta = pset.nominal * np.random.default_rng(0).uniform(0.5, 1.5, pset.size)
    masses = {link: theta[k] for k, name in enumerate(FIVE_BAR_GROUPS)
              for link in FIVE_BAR_GROUPS[name]}
    W_true, tau = _dynamics_torque(with_masses, "five_bar", masses, ("distal_1", [0.16, 0, 0], theta[2]))
    # same states (the sampling is kinematic) and the π-regressor does not depend on π
    # the same states on two back ends (compiled for W, Pinocchio for the edited
    # URDF): equal to their 1e-12 agreement (tests/test_backends.py)
    np.testing.assert_allclose(W_true, W, rtol=1e-12, atol=1e-12 * np.abs(W).max())
    ident = P.identify(pset, W, tau)
    assert ident.rank == 3 and np.isfinite(ident.condition_number)
    np.testing.assert_allclose(ident.theta, theta, rtol=1e-10)
    assert ident.residual_rms <= 1e-12 * np.sqrt(np.mean(tau ** 2))


def test_payload_with_inertia_scales_with_mass(five_bar_samples):
    mech, _, _ = five_bar_samples
    inertia_payload = np.diag([1e-5, 2e-5, 3e-5])
    ps = P.payload_set(mech, "distal_2", [0.1, 0.0, 0.01], mass=0.1, inertia=inertia_payload)
    body = 10 * (mech.model.frames[mech.model.getFrameId("distal_2")].parentJoint - 1)
    pi = ps.pi([0.2])[body:body + 10]
    assert pi[0] == pytest.approx(0.2)
    np.testing.assert_allclose(pi, 2 * ps.pi([0.1])[body:body + 10], rtol=1e-15)


def test_thesis_set_recovery(prr_samples, with_masses):
    mech, W, _ = prr_samples
    pset = P.thesis_set(mech)
    assert pset.names == ("m_platform", "m_link", "m_bracket")
    # π(θ_nominal) rebuilds the URDF's π: same sums of the same decimals, ulps of ~10 kg·m
    np.testing.assert_allclose(pset.pi(pset.nominal), _pi0(mech), rtol=0, atol=1e-14)
    theta = pset.nominal * np.random.default_rng(1).uniform(0.5, 1.5, pset.size)
    masses = {link: theta[k] for k, name in enumerate(P.THESIS_GROUPS)
              for link in P.THESIS_GROUPS[name]}
    W_true, tau = _dynamics_torque(with_masses, "prr", masses)
    # the same states on two back ends (compiled for W, Pinocchio for the edited
    # URDF): equal to their 1e-12 agreement (tests/test_backends.py)
    np.testing.assert_allclose(W_true, W, rtol=1e-12, atol=1e-12 * np.abs(W).max())
    ident = P.identify(pset, W, tau)
    # noiseless least squares on torques of the edited URDF's RNEA: error ≈
    # cond(W E) (25 here) × ε·‖θ‖ ≈ 1e-14, bound 1e-10 for other draws
    np.testing.assert_allclose(ident.theta, theta, rtol=1e-10)


def test_known_inertia_represents_a_point_mass_at_the_centre_of_mass(prr_samples):
    """``mass_set(..., inertia="known")``: θ is a body's mass at its centre
    of mass c, its rotational inertia about c known. The lab's carried-mass
    draw is a point mass at the task frame ``platform_center``, which sits
    at the platform's c: the known reading represents platform + δm
    exactly (θ = m + δm; π to the ulps of its ~0.1 kg m entries), the
    scaled reading (rotational inertia ∝ mass) cannot: it leaves about
    δm/m · I_c ≈ 1e-4 kg m² unexplained (asserted > 1e-5). At the nominal
    masses both give the model's π."""
    mech = prr_samples[0]
    model = mech.model
    j, body = P.link_inertia(mech, "platform")
    centre = model.frames[model.getFrameId("platform_center")]
    assert centre.parentJoint == j
    np.testing.assert_allclose(centre.placement.translation, body.lever, rtol=0, atol=1e-15)
    dm = 0.08
    pi = _pi0(mech) + P.payload_set(mech, "platform_center", np.zeros(3), mass=dm).pi([dm])
    residual = {}
    for inertia in P.MASS_INERTIA:
        ps = P.thesis_set(mech, inertia)
        np.testing.assert_allclose(ps.pi(ps.nominal), _pi0(mech), rtol=0, atol=1e-14)
        th, *_ = np.linalg.lstsq(ps.E, pi - ps.pi_fixed, rcond=None)
        residual[inertia] = np.abs(ps.pi(th) - pi).max()
        if inertia == "known":
            np.testing.assert_allclose(th, ps.nominal + [dm, 0, 0], rtol=0, atol=1e-13)
    assert residual["known"] <= 1e-14 and residual["scaled"] > 1e-5
    with pytest.raises(InputValueError, match="inertia must be one of"):
        P.mass_set(mech, P.THESIS_GROUPS, inertia="uniform")


@pytest.mark.parametrize("which", ["five_bar", "prr"])
def test_base_parameters_reproduce_tau(which, request):
    """W π = W_b π_b at new states, for the model's π and a random π; W_b has
    full column rank. 1e-10 relative: β = R11⁻¹R12 carries the conditioning of
    the kept columns (≲ 1e4 after scaling) times eps."""
    mech, W, tau = request.getfixturevalue(f"{which}_samples")
    full = P.full_set(mech)
    base = P.base_parameters(W, full.names)
    assert 0 < base.rank < W.shape[1]
    W2, tau2 = P.stacked_regressor(mech, n_states=20, seed=17)
    Wb = base.regressor(W2)
    assert np.linalg.matrix_rank(Wb) == base.rank
    pi0 = full.nominal
    assert np.linalg.norm(Wb @ base.of(pi0) - tau2) <= 1e-10 * np.linalg.norm(tau2)
    pi = np.random.default_rng(4).normal(size=pi0.size)
    ref = W2 @ pi
    assert np.linalg.norm(Wb @ base.of(pi) - ref) <= 1e-10 * np.linalg.norm(ref)


def test_bad_input_raises_typed_errors(five_bar_samples):
    mech, W, tau = five_bar_samples
    with pytest.raises(InputValueError):
        P.mass_set(mech, {"m": ("no_such_link",)})
    with pytest.raises(InputValueError):                   # different nominal masses
        P.mass_set(mech, {"m": ("proximal_1", "distal_1")})
    with pytest.raises(InputValueError):
        P.payload_set(mech, "distal_1", [0.0, 0.0], mass=1.0)
    with pytest.raises(InputValueError):
        P.payload_set(mech, "distal_1", [0.0, 0.0, 0.0], mass=-1.0)
    pset = P.mass_set(mech, FIVE_BAR_GROUPS)
    with pytest.raises(InputValueError):
        pset.pi([1.0])
    with pytest.raises(InputValueError):                   # would count the rest twice
        P.mass_set(mech, {"a": "proximal_1"}) + P.mass_set(mech, {"b": "distal_1"})
    with pytest.raises(InputValueError):
        P.identify(pset, W, tau[:-1])
    with pytest.raises(InputValueError):                   # 2 rows cannot fix 40 parameters
        P.identify(P.full_set(mech), W[:2], tau[:2])
