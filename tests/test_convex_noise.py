"""The encoder in the discrete C-S design (control/convex/noise.py): the
reading error's deviation, its share of the task error on the 1 kHz loop,
and the multi-model LP's cuts with it."""
import types

import numpy as np
import pytest

from prr_dyn.control.convex import multimodel, noise, sampled, samples
from prr_dyn.control.convex.statespace import DiscreteStateSpace
from prr_dyn.errors import InputValueError
from prr_dyn.simulation.config import SensorConfig
from prr_dyn.simulation.simulator import Simulator

DT = 1e-3


def test_reading_error_deviation_is_noise_plus_quantization():
    """The simulator's reading δ·round((q + ν)/δ) minus q over 2·10⁵ random
    positions: mean 0 and standard deviation √(σ² + δ²/12) (noise.py,
    Widrow's condition). The standard error of a deviation estimated from
    N samples is s/√(2N) = 0.16 %: tolerance 1 % (6 standard errors); of the
    mean s/√N = 0.2 % of s: tolerance 1 % of s."""
    sens = SensorConfig()
    enc = noise.EncoderNoise.of(sens)
    rng = np.random.default_rng(3)
    N = 200_000
    q = rng.uniform(-0.05, 0.05, N)
    nu = rng.normal(size=N) * sens.noise_std
    err = Simulator.first_reading(types.SimpleNamespace(sensors=sens), q, nu) - q
    assert enc.std == pytest.approx(np.sqrt(0.75e-6 ** 2 + 1.5e-6 ** 2 / 12), rel=1e-12)
    assert err.std() == pytest.approx(enc.std, rel=0.01)
    assert abs(err.mean()) <= 0.01 * enc.std
    with pytest.raises(InputValueError):
        noise.EncoderNoise(1.5e-6, -1.0)


def test_noise_gram_is_the_task_error_covariance():
    """On a 1 kHz PD loop driven by white reading errors of deviation s, the
    empirical covariance of J e_k over 4000 realizations equals s²Γ_k
    (noise.cross_gram) at three samples k. A variance estimated from R
    samples has relative standard error √(2/R) = 2.2 %: tolerance 10 % of
    the largest eigenvalue (4.5 standard errors)."""
    n = 2
    P = sampled.discrete_plant(n, DT, 0.28)
    K = samples.SampleController("H", 100.0 ** 2, 2 * 0.7 * 100.0, np.eye(n))
    cl = K.closed_loop(P)
    t = np.arange(300) * DT
    J = np.tile(np.array([[1.0, 0.5], [-0.3, 2.0]]), (t.size, 1, 1))
    s = 1e-6
    G = noise.cross_gram(noise.impulse_responses([cl], t, n), J, s)[0, 0]
    sub = samples.noise_map(cl, n)
    R = 4000
    rng = np.random.default_rng(5)
    x = np.zeros((R, sub.nx))
    cov = {}
    for k in range(t.size):
        w = rng.normal(size=(R, n)) * s
        e = x @ sub.C.T + w @ sub.D.T
        if k in (20, 150, 299):
            dx = e @ J[k].T
            cov[k] = dx.T @ dx / R
        x = x @ sub.A.T + w @ sub.B.T
    for k, C in cov.items():
        assert np.linalg.norm(C - G[k], 2) <= 0.1 * np.linalg.eigvalsh(G[k])[-1], k


def test_cut_supports_the_specification():
    """φ(λ) = ‖Σλⱼaⱼ‖ + √λ_max(Σλⱼλₗ G^{jl}): the cut at λ is exact there
    and below φ at every other λ' (Cauchy-Schwarz), to round-off."""
    rng = np.random.default_rng(11)
    m, p = 3, 7
    a = rng.normal(size=(m, 2))
    Gj = rng.normal(size=(m, 2, p))
    gram = np.einsum("jap,lbp->jlab", Gj, Gj)

    def phi(lam):
        V = (lam @ a)[None, None]
        return noise.worst(V, np.einsum("jlab,j,l->ab", gram, lam, lam)[None])[0][0, 0]
    for lam in rng.dirichlet(np.ones(m), size=5):
        V = (lam @ a)[None, None]
        _, u, w = noise.worst(V, np.einsum("jlab,j,l->ab", gram, lam, lam)[None])
        row = noise.cut(a, gram, lam, u[0, 0], w[0])
        assert row @ lam == pytest.approx(phi(lam), rel=1e-12)
        for lam2 in rng.dirichlet(np.ones(m), size=20):
            assert row @ lam2 <= phi(lam2) * (1 + 1e-12)


def test_multimodel_lp_with_the_encoder_share():
    """Two samples, one signal, one sample time: Δx = (4λ₁ − 1, 1) and
    reading-error maps g·(±1, 0), so the combination's share is g|2λ₁ − 1|;
    bound 2 on PPA, R as in test_convex_lp. The LP's slack must be the
    largest of min(1 − (‖Δx‖ + g|2λ₁ − 1|)/2, 1 − |4λ₁ − 2|) on a fine grid
    (cutting planes stop within CUT_TOL; the grid is 5e-6 fine), and the
    share lowers it."""
    errors = np.array([[[[3.0, 1.0]]], [[[-1.0, 1.0]]]])
    T = [DiscreteStateSpace.static([[2.0]], DT), DiscreteStateSpace.static([[-2.0]], DT)]
    b, spec = np.full((1, 1), 2.0), np.full((1, 1), "PPA", dtype=object)
    g = 0.3
    Gj = np.array([[[g], [0.0]], [[-g], [0.0]]])                  # (m, 2, p)
    gram = np.einsum("jap,lbp->jlab", Gj, Gj)[:, :, None]          # (m, m, N=1, 2, 2)
    res = multimodel.solve(errors, T, b, spec, 1.0, gram=gram)
    free = multimodel.solve(errors, T, b, spec, 1.0)
    lam1 = np.linspace(0, 1, 200001)
    exact = np.minimum(1 - (np.hypot(4 * lam1 - 1, 1) + g * np.abs(2 * lam1 - 1)) / 2,
                       1 - np.abs(4 * lam1 - 2))
    assert res.feasible and res.min_slack == pytest.approx(exact.max(), abs=1e-5)
    assert res.lam[0] == pytest.approx(lam1[np.argmax(exact)], abs=1e-4)
    assert res.min_slack < free.min_slack - 0.01


def test_continuous_loop_has_no_encoder_input():
    from prr_dyn.control.convex.statespace import StateSpace
    with pytest.raises(InputValueError):
        samples.noise_map(StateSpace.static(np.zeros((9, 12))), 3)



@pytest.mark.parametrize("kappa", [-0.5, float("nan"), float("inf"), "1", True])
def test_design_kappa_bad_input(kappa):
    """A negative or non-finite encoder multiple is refused before any
    design work (it used to fall through ``kappa > 0`` as 'left out')."""
    from prr_dyn.control.convex import design
    with pytest.raises(InputValueError, match="kappa"):
        design.problem(None, kappa=kappa)
