"""Synchronized control (3.5)-(3.16): the synchronization error and the closed loop."""
from __future__ import annotations

import numpy as np
import pytest

from prr_dyn.control.laws.sync import coupling_function
from prr_dyn.control.synchronized import checked_zeta
from prr_dyn.errors import InputValueError
from prr_dyn.thesis import prr as prr_mod


def lyapunov_313(err, gains):
    """V (3.13) = ½[r̄ᵀHr̄ + e*ᵀK_e e*] per sample."""
    ke = np.asarray(gains["ke_N_per_m"])
    r, es = err["r"], err["estar"]
    return 0.5 * (np.einsum("ki,kij,kj->k", r, err["H"], r) + np.einsum("ki,ij,kj->k", es, ke, es))


# ---------------------------------------------------------------------------
# the synchronization error (3.5)
# ---------------------------------------------------------------------------

def test_synchronization_error_is_the_reflected_platform_velocity_error(prr):
    """ζ = 1, ‖I − J_p(J_p^d)⁻¹‖∞ ≤ 1: ε = ė + E = J_p(q)(ẋ − ẋ^d) exactly (3.4);
    J_p = J_p^d gives E = 0; beyond ζ, E is the normalized branch of (3.5)."""
    geom = prr_mod.geometry(prr)
    xd = np.array([0.030, 0.020, np.deg2rad(45.0)])
    x = xd + np.array([0.4e-3, -0.3e-3, np.deg2rad(0.05)])
    Jd, J = prr_mod.jacobian_p(geom, xd), prr_mod.jacobian_p(geom, x)
    dxd = np.array([0.12, -0.05, 0.3])
    dx = dxd + np.array([2e-3, 1e-3, -0.01])
    dqd, dq = Jd @ dxd, J @ dx
    coupling = coupling_function(3, 3)              # the law's own (3.5) term

    def term(Jp, Jp_d, zeta):
        E, norm = coupling(Jp, Jp_d, dqd, zeta)
        return np.array(E).ravel(), float(norm)
    E, norm = term(J, Jd, 1.0)
    assert 0 < norm < 1
    np.testing.assert_allclose((dq - dqd) + E, J @ (dx - dxd), atol=1e-15)
    E0, n0 = term(Jd, Jd, 1.0)
    assert n0 < 1e-12 and np.abs(E0).max() < 1e-15
    M = np.eye(3) - J @ np.linalg.inv(Jd)           # ‖M‖∞ > ζ: E = M q̇^d / ‖M‖∞
    np.testing.assert_allclose(term(J, Jd, norm / 2)[0], M @ dqd / norm, rtol=1e-12)
    for bad in (0.0, -1.0, float("nan"), "x"):
        with pytest.raises(InputValueError):
            checked_zeta(bad)


# ---------------------------------------------------------------------------
# closed loop
# ---------------------------------------------------------------------------

def test_lyapunov_313_non_increasing_gamma_zero(prr, fine_loop):
    """Γ = 0, exact model, exact measurements, 5 kHz: V (3.13) never rises by
    more than the discretization error (1e-4 V(0) per step) and decays."""
    st = fine_loop.fine_setup(prr)
    res, ctrl, _ = fine_loop.run_from_offset(prr, st, "sync", gamma=0.0, **fine_loop.PLAIN)
    g = ctrl.gains()
    V = lyapunov_313(fine_loop.true_errors(prr, res, st.reference, g), g)
    dV = np.diff(V)
    print(f"V(0) = {V[0]:.3g} J, max step increase {dV.max():.3g} J, V(end) = {V[-1]:.3g} J")
    assert V[0] > 0
    assert dV.max() <= 1e-4 * V[0], (dV.max(), V[0])
    assert V[-1] < 1e-3 * V[0]


def test_closed_loop_312_gamma_nonzero(prr, fine_loop):
    """Γ ≠ 0 (ΛΓ = 0.06): the closed loop satisfies (3.12) within the
    discretization error, and V̇ = −r̄ᵀK_r r̄ − e*ᵀΛK_e e* + e*ᵀK_eΓε̇: the
    extra term (docs/departures.md §3) is reported, not assumed away."""
    st = fine_loop.fine_setup(prr, duration=0.3)
    res, ctrl, _ = fine_loop.run_from_offset(prr, st, "sync", **fine_loop.PLAIN)
    g = ctrl.gains()
    assert min(g["gamma_s"]) > 0
    err = fine_loop.true_errors(prr, res, st.reference, g)
    kr, ke = np.asarray(g["kr_N_s_per_m"]), np.asarray(g["ke_N_per_m"])
    lam, gam = np.asarray(g["lambda_per_s"]), np.asarray(g["gamma_s"])
    h = fine_loop.FINE_DT
    r, es, H, C = err["r"], err["estar"], err["H"], err["C"]
    k = slice(1, -1)
    dr = (r[2:] - r[:-2]) / (2 * h)
    lhs = np.einsum("kij,kj->ki", H[k], dr) + np.einsum("kij,kj->ki", C[k], r[k]) \
        + r[k] @ kr.T + es[k] @ ke.T                                        # (3.12)
    scale = np.abs(r[k] @ kr.T).max() + np.abs(es[k] @ ke.T).max()
    # away from the trapezoid's acceleration switches (±1 ms; the first
    # acceleration phase of ch4-line lasts 2 ms) and the start (5 ms)
    t = res.t[k]
    ok = t >= 5e-3
    for tj in res.t[np.flatnonzero(np.abs(np.diff(st.reference.ddq, axis=0)).max(axis=1) > 1.0)]:
        ok &= np.abs(t - tj) > 1e-3
    rel = np.abs(lhs[ok]).max() / scale
    V = lyapunov_313(err, g)
    dV = (V[2:] - V[:-2]) / (2 * h)
    deps = (err["eps"][2:] - err["eps"][:-2]) / (2 * h)
    extra = np.einsum("ki,ij,kj->k", es[k], ke * gam[None, :], deps)      # e*ᵀ K_e Γ ε̇
    model_dV = -np.einsum("ki,ij,kj->k", r[k], kr, r[k]) \
        - np.einsum("ki,ij,kj->k", es[k], lam[:, None] * ke, es[k]) + extra
    mis = np.abs(dV[ok] - model_dV[ok]).max() / np.abs(dV[ok]).max()
    print(f"(3.12) residual / feedback scale: {rel:.3g}; max |e*ᵀK_eΓε̇| = {np.abs(extra).max():.3g} W "
          f"against max |V̇| = {np.abs(dV).max():.3g} W; V̇ model mismatch {mis:.3g}; "
          f"samples with V̇ > 0: {int(np.sum(dV > 0))} of {dV.size}")
    assert rel < 0.02, rel                           # O(Δt): 0.019, 0.0086, 0.0041 at 0.4, 0.2, 0.1 ms
    assert mis < 0.03, mis
    # Γ ≠ 0: the extra term is there and not negligible (measured 0.87 W
    # against |V̇| up to 236 W, i.e. 4e-3; a tenth of that is the bound)
    assert np.abs(extra).max() > 3e-4 * np.abs(dV).max()
