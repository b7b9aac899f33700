"""The closure solve on casadi symbols: Newton on the passive coordinates,
on the configuration Lie group (:mod:`prr_dyn.symbolic.lie`), and the
least-squares solve it and the reduced model share (thesis ch. 2, (2.6)).

Configurations q have nq entries (a ball joint's unit quaternion), steps
δ the nv velocity coordinates; a step is applied as q ⊕ δ (q_s ⊗ exp(δ_s)
on a ball joint, q + δ on a 1-DoF joint). Only the passive coordinates
move: actuated joints are 1-DoF (nq = nv = 1), so q_a enters as it is.
"""
from __future__ import annotations

import casadi as ca

from . import lie

__all__ = ["NEWTON_ITERATIONS", "solve", "newton_step", "closure_function"]

#: Maximum Newton iterations of the closure solve. Newton converges
#: quadratically: from a warm start within 1 mm (a 1 kHz step at 1 m/s) the
#: error goes 1e-3 → 1e-6 → 1e-12 → round-off in 3 steps; a cold start from
#: the neutral configuration at ±20 mm / ±0.2 rad needs 5-6 (measured). The
#: solve stops early at convergence; the converged flag tells when it did not.
NEWTON_ITERATIONS = 12


def solve(A, B):
    """A⁺B for A of full column rank (square: A⁻¹B; tall and consistent: the
    least-squares solution), through a thin QR (A = QR, R triangular) and
    one step of iterative refinement x ← x + R⁻¹Qᵀ(B − A x). CasADi's
    symbolic QR is Gram-Schmidt, not backward stable: without the
    refinement K T = 0 held only to 4e-13 against Pinocchio's SVD's 6e-15 on
    the collection's Delta (K_p conditioned 2e4), and the finite-difference
    check of Ṫ failed. The normal equations AᵀA would square the condition."""
    Q, R = ca.qr(A)
    x = ca.solve(R, ca.mtimes(Q.T, B))
    return x + ca.solve(R, ca.mtimes(Q.T, B - ca.mtimes(A, x)))


def _embed(model, ip, x):
    """The nv-vector with x at the passive velocity indices ``ip``, 0 elsewhere."""
    dv = (ca.SX if isinstance(x, ca.SX) else ca.MX).zeros(model.nv)
    for k, i in enumerate(ip):
        dv[i] = x[k]
    return dv


def newton_step(model, ip, phi_r, Kp, q):
    """One Newton (Gauss-Newton if K_r,p is tall) step of the closure on the
    group: q ⊕ (−K_r,p⁺ Φ_r) on the passive coordinates ``ip`` (velocity
    indices), from the kept residual rows ``phi_r`` = Φ_r(q) (m | rad) and
    their passive tangent Jacobian ``Kp`` = K_r,p(q), both at q."""
    return lie.integrate(model, q, _embed(model, ip, -solve(Kp, phi_r)))


def _chart(model, ip, q0, x):
    """The configuration at chart point x (n_p,) around q0: a passive 1-DoF
    coordinate is x itself (the identity chart of R), a passive ball's
    quaternion q0_s ⊗ exp(x_s), renormalized (the exponential chart at q0_s)."""
    q = type(q0)(q0)
    ball = {iv: iq for iq, iv in lie.balls(model)}
    scalar = {model.idx_vs[j]: model.idx_qs[j] for j in range(1, model.njoints) if model.nvs[j] == 1}
    for k, iv in enumerate(ip):
        if iv in ball:
            r = lie.quaternion_product(q0[ball[iv]:ball[iv] + 4], lie.quaternion_exp(x[k:k + 3]))
            q[ball[iv]:ball[iv] + 4] = r / ca.norm_2(r)
        elif iv in scalar:
            q[scalar[iv]] = x[k]
    return q


def _chart_origin(model, ip, q0):
    """The chart point of q0 itself: q0's passive 1-DoF coordinates, 0 on the balls."""
    scalar = {model.idx_vs[j]: model.idx_qs[j] for j in range(1, model.njoints) if model.nvs[j] == 1}
    return ca.vertcat(*[q0[scalar[iv]] if iv in scalar else 0 for iv in ip])


def closure_function(mech, q, phi, Kr, rows, tol, max_iter, method="rootfinder", gam=None):
    """closure(q_a, q_guess[, geometry]) -> (q, residual, converged).

    ``q`` the configuration symbol (nq), ``phi`` Φ(q), ``Kr`` the kept rows
    of the tangent K (rows × nv). Newton on the passive coordinates of the
    kept rows from q₀ = q_guess with q[actuated] = q_a. Square K_r,p (every
    built-in mechanism): CasADi's ``fast_newton`` rootfinder on
    Φ_r(q(x)) = 0, x ∈ R^{n_p} in a chart at q₀ (:func:`_chart`: the
    coordinate itself on a 1-DoF joint, q₀_s ⊗ exp(x_s) on a ball, a
    diffeomorphism for |x_s| < π, far beyond a step's motion), which stops
    as soon as max |Φ_r| ≤ tol (code-generated as a loop with early exit: a
    warm start takes 2-3 iterations), at most ``max_iter``. Tall
    K_r,p, or ``method="unrolled"``: ``max_iter`` unrolled steps
    q ← q ⊕ (−K_r,p⁺ Φ_r) (Gauss-Newton by the thin QR if tall), all of
    them executed. ``converged`` is 1 iff max |Φ(q)| ≤ tol over all rows
    (NaN counts as not converged). ``gam``: the symbol γ of the plant's
    variant (last input ``geometry``).
    """
    model = mech.model
    nq, n = model.nq, mech.n
    ia, ip = [int(i) for i in mech.idx_qa], [int(i) for i in mech.idx_p]
    r_idx = [int(r) for r in rows]
    sg = [] if gam is None else [gam]                 # the geometry symbol, if any
    phi_fun = ca.Function("closure_phi", [q] + sg, [phi if phi.shape[0] else ca.SX.zeros(1)])

    def start(sym, q_guess, q_a):
        q0 = sym(q_guess)
        for k, i in enumerate(ia):
            q0[i] = q_a[k]
        return q0

    def result(qk, g_in):
        res = phi_fun(qk, *g_in)
        # every row compared on its own: mmax skips NaN (C fmax), so a NaN
        # residual would pass max|Φ| <= tol; a comparison with NaN is false
        ok = 1
        for i in range(res.shape[0]):
            ok = ca.logic_and(ok, ca.fabs(res[i]) <= tol)
        ok = ca.if_else(ok, 1, 0)
        return [qk, res, ok]

    names = (["q_a", "q_guess"] + (["geometry"] if sg else []), ["q", "residual", "converged"])
    if method == "rootfinder" and ip and Kr.shape[0] == len(ip):
        # the balls' charts are centred at q_guess, a parameter; without balls
        # every coordinate is actuated or passive and q_guess only starts x
        balls = bool(lie.balls(model))
        x, qa_s, qg_s = ca.SX.sym("q_p", len(ip)), ca.SX.sym("q_a", n), ca.SX.sym("q_guess", nq)
        qx = _chart(model, ip, start(ca.SX, qg_s if balls else ca.SX.zeros(nq), qa_s), x)
        g = ca.Function("closure_residual", [x, ca.vertcat(qa_s, *([qg_s] if balls else []), *sg)],
                        [ca.substitute(phi[r_idx], q, qx)])
        rf = ca.rootfinder("closure_newton", "fast_newton", g,
                           {"abstol": tol, "abstolStep": 0.0, "max_iter": max_iter,
                            "error_on_fail": False})
        q_a, q_guess = ca.MX.sym("q_a", n), ca.MX.sym("q_guess", nq)
        mg = [ca.MX.sym("geometry", gam.shape[0])] if sg else []
        xp = rf(_chart_origin(model, ip, q_guess), ca.vertcat(q_a, *([q_guess] if balls else []), *mg))
        qk = _chart(model, ip, start(ca.MX, q_guess, q_a), xp)
        return ca.Function("closure", [q_a, q_guess] + mg, [ca.densify(o) for o in result(qk, mg)],
                           *names)
    q_a, q_guess = ca.SX.sym("q_a", n), ca.SX.sym("q_guess", nq)
    rfun = ca.Function("phi_r", [q] + sg, [phi[r_idx] if r_idx else ca.SX(0, 1),
                                           Kr[:, ip] if ip else ca.SX(0, 0)])
    qk = start(ca.SX, q_guess, q_a)
    if ip and r_idx:
        for _ in range(max_iter):
            qk = newton_step(model, ip, *rfun(qk, *sg), qk)
    return ca.Function("closure", [q_a, q_guess] + sg, [ca.densify(ca.cse(o)) for o in result(qk, sg)],
                       *names)
