"""Cramér-Rao bounds from the encoder noise and the estimators' efficiency
(prr_dyn.identification.efficiency, prr_dyn.thesis.estimation)."""
import json

import numpy as np
import pytest

from prr_dyn.errors import InputValueError
from prr_dyn.identification import efficiency
from prr_dyn.identification.efficiency import MomentumData
from prr_dyn.model.encoders import SensorConfig
from prr_dyn.thesis import estimation


def _synthetic(seed=0, J=40, n=3, p=3):
    """Window equations with correlated, known noise: A (J, n, p), Σ_j = L_j L_jᵀ."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(J, n, p))
    L = np.tril(rng.normal(size=(J, n, n))) + 2 * np.eye(n)
    return A, np.einsum("jik,jlk->jil", L, L), L


def test_reading_variance_is_gaussian_plus_quantization():
    """σ_y² = σ_g² + δ²/12: 0.5 count of 1.5 µm and the count itself, 0.866 µm."""
    s = SensorConfig()
    assert efficiency.reading_variance(s) == pytest.approx(s.noise_std ** 2 + s.resolution ** 2 / 12, rel=1e-12)
    assert np.sqrt(efficiency.reading_variance(s)) == pytest.approx(0.866e-6, rel=1e-3)
    assert efficiency.reading_variance(SensorConfig.exact()) == 0.0


def test_crb_of_a_scalar_regression_is_its_closed_form():
    """b_j = a_j θ + e_j, var σ_j²: the bound is (Σ a_j²/σ_j²)^(−1/2) (to rounding)."""
    a = np.array([1.0, -2.0, 0.5, 3.0])
    s2 = np.array([0.1, 0.4, 0.2, 1.0])
    d = MomentumData(a.reshape(-1, 1, 1), np.zeros((4, 1)), s2.reshape(-1, 1, 1), np.zeros((4, 2), int))
    assert efficiency.cramer_rao(d)[0] == pytest.approx(np.sum(a ** 2 / s2) ** -0.5, rel=1e-12)


def test_crb_of_correlated_windows_is_the_inverse_information():
    """The bound equals √diag((Σ A_jᵀ Σ_j⁻¹ A_j)⁻¹), built here from the whitened stack."""
    A, cov, L = _synthetic()
    Aw = np.concatenate([np.linalg.solve(Lj, Aj) for Lj, Aj in zip(L, A, strict=True)])
    expected = np.sqrt(np.diag(np.linalg.inv(Aw.T @ Aw)))
    d = MomentumData(A, np.zeros(A.shape[:2]), cov, np.zeros((len(A), 2), int))
    np.testing.assert_allclose(efficiency.cramer_rao(d), expected, rtol=1e-10)


def test_singular_information_is_refused():
    A = np.zeros((5, 1, 2))
    A[:, 0, 0] = 1.0                              # the second parameter never appears
    d = MomentumData(A, np.zeros((5, 1)), np.ones((5, 1, 1)), np.zeros((5, 2), int))
    with pytest.raises(InputValueError, match="singular"):
        efficiency.cramer_rao(d)


def test_batch_least_squares_spread_meets_the_bound():
    """Over N = 400 noise draws of a regression with known correlated noise,
    the weighted LS spread equals the bound: a sample std over N runs has a
    relative std ≈ 1/√(2(N − 1)) = 3.5 %, so 4 of those (14 %) bound the
    difference without a false alarm (seeded: deterministic anyway); the
    mean is within 4 standard errors of θ."""
    A, cov, L = _synthetic()
    theta = np.array([4.0, 0.36, 3.5])
    d0 = MomentumData(A, np.einsum("jnp,p->jn", A, theta), cov, np.zeros((len(A), 2), int))
    rng = np.random.default_rng(1)
    N = 400
    est = np.array([efficiency.batch_least_squares(MomentumData(
        A, d0.b + np.einsum("jik,jk->ji", L, rng.normal(size=d0.b.shape)), cov, d0.windows))
        for _ in range(N)])
    crb = efficiency.cramer_rao(d0)
    tol = 4 / np.sqrt(2 * (N - 1))
    np.testing.assert_allclose(est.std(axis=0, ddof=1) / crb, 1.0, atol=tol)
    assert np.all(np.abs(est.mean(axis=0) - theta) < 4 * crb / np.sqrt(N))


def test_windows_share_no_reading():
    w = efficiency.windows(1000, 200)
    assert np.all(w[:, 1] - w[:, 0] == 200)
    assert np.all(w[1:, 0] >= w[:-1, 1] + 2)      # half-sample b uses readings b−1, b; next a uses a−1, a
    assert w[-1, 1] <= 1000
    with pytest.raises(InputValueError, match="no window"):
        efficiency.windows(100, 200)
    with pytest.raises(InputValueError, match="window"):
        efficiency.windows(100, 0)


@pytest.fixture(scope="module")
def multisine_runs(prr):
    """3 seeds of A-S on 2 s of the multi-sine, plant without the unmodelled damping."""
    from prr_dyn.simulation.simulator import PlantConfig
    from prr_dyn.thesis import reproduce
    st = reproduce.excitation_setup(prr, duration=2.0, plant=PlantConfig.default(prr, damping=0.0))
    return st, estimation.study(st, "as", 3)


def test_noise_free_readings_recover_the_masses_well_inside_the_bound(prr, multisine_runs):
    """The window equations hold on the true q_a to ≤ 10 % of the bound at
    the default window: what the model leaves out (trapezoidal bias
    integral, O(Δt²) half-sample velocity) cannot pass for noise."""
    from prr_dyn.simulation.batch import simulate_batch
    st, res = multisine_runs
    b = simulate_batch(st, "as", seeds=[0], signals=True)
    r, pset = b.results[0], b.controllers[0].pset
    d = efficiency.momentum_regression(prr, pset, r.q, r.tau, r.dt, efficiency.reading_variance(SensorConfig()),
                                       q_guess=r.q_full)
    err = efficiency.batch_least_squares(d) - res["true"]
    assert np.all(np.abs(err) <= 0.1 * res["crb"]), (err, res["crb"])


def test_momentum_regression_refuses_bad_input(prr):
    from prr_dyn.identification.friction import friction_set
    from prr_dyn.identification.parameters import thesis_set
    y = np.zeros((500, 3))
    with pytest.raises(InputValueError, match="friction"):
        efficiency.momentum_regression(prr, thesis_set(prr) + friction_set(prr), y, y, 1e-3, 1e-12)
    with pytest.raises(InputValueError, match="finite"):
        efficiency.momentum_regression(prr, thesis_set(prr), y, y[:, :2], 1e-3, 1e-12)
    with pytest.raises(InputValueError, match="dt"):
        efficiency.momentum_regression(prr, thesis_set(prr), y, y, 0.0, 1e-12)


def test_estimation_json_schema(multisine_runs, tmp_path):
    """One row per parameter and estimator with exactly the fields asked
    for; ratio = spread / crb; the section has one table line per row."""
    _, res = multisine_runs
    md, doc = estimation.write(tmp_path, {"multi-sine, as runs": res}, plant="test")
    rows = json.loads((tmp_path / "estimation.json").read_text())
    assert len(rows) == len(res["names"]) * len(estimation.ESTIMATORS)
    for r in rows:
        assert tuple(r) == estimation.FIELDS
        assert r["estimator"] in estimation.ESTIMATORS and r["trajectory"] == "multi-sine, as runs"
        assert r["ratio"] == pytest.approx(r["spread"] / r["crb"], rel=1e-12)
        assert r["ci95"][0] <= r["ci95"][1] and r["crb"] > 0
    assert {(r["parameter"], r["estimator"]) for r in rows} == \
        {(p, e) for p in res["names"] for e in estimation.ESTIMATORS}
    assert sum(line.startswith("| multi-sine") for line in md) == len(rows)


def test_study_refuses_too_few_runs(multisine_runs):
    with pytest.raises(InputValueError, match="runs"):
        estimation.study(multisine_runs[0], "as", 1)
