"""Small, numerically careful continuous- and discrete-time state-space classes.

Used for the feedback-linearized plant of ch. 6 (6.23)-(6.28), (6.62), the
sample closed loops (6.42)-(6.43), the Youla parameters and the combined
controller (6.8)-(6.10). python-control is not a dependency (and its import
name clashes with ours, docs/architecture.md, "Layout"); scipy.signal's LTI classes carry no
LFT, no minimal realization and no H∞ norm, so the few operations needed are
written here:

* frequency response by a linear solve (never by forming (sI − A)⁻¹);
* the linear fractional transformation (LFT) of a plant with a controller;
* parallel sums and scalar weights (convex combinations);
* a minimal realization by orthogonal staircase reduction (SVD rank
  decisions, no Krylov matrices, so unstable systems are handled too);
* discretization: Tustin (bilinear) and zero-order hold (matrix exponential);
* time responses with an exact first-order hold of sampled inputs.

:class:`DiscreteStateSpace` (x_{k+1} = A x_k + B u_k, sample time Δt) has the
same algebra (LFT, sums, minimal realization, sub-systems) with z in place of
s: frequency responses on the unit circle z = e^{jωΔt}, stability |z| < 1,
time responses by the recursion itself. :func:`lft` and :func:`parallel`
keep the time domain of their operands (mixing them is refused).

Sign convention: a controller is connected as u = K y (the thesis's (6.3));
a negative-feedback PD is K = −K̂.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from prr_dyn.errors import InputValueError


def _mat(x, name) -> np.ndarray:
    a = np.atleast_2d(np.asarray(x, dtype=float))
    if a.ndim != 2 or not np.all(np.isfinite(a)):
        raise InputValueError(f"{name} must be a finite 2-D array")
    return a


@dataclass(frozen=True)
class StateSpace:
    """ẋ = A x + B u, y = C x + D u (continuous time, s in 1/s)."""
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self):
        D = _mat(self.D, "D")
        A = np.asarray(self.A, float)
        nx = int(round(np.sqrt(A.size)))
        A = A.reshape(nx, nx) if A.size == nx * nx else A
        B = np.asarray(self.B, float).reshape(nx, D.shape[1])
        C = np.asarray(self.C, float).reshape(D.shape[0], nx)
        if A.shape != (nx, nx):
            raise InputValueError(f"A must be square, got {A.shape}")
        for name, m in (("A", A), ("B", B), ("C", C)):
            if not np.all(np.isfinite(m)):
                raise InputValueError(f"{name} holds NaN or inf")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "D", D)

    def _like(self, A, B, C, D) -> StateSpace:
        """A system of the same time domain (and sample time)."""
        return StateSpace(A, B, C, D)

    def _points(self, omega) -> np.ndarray:
        """The points of the stability boundary at frequencies ω (rad/s): jω."""
        return 1j * np.asarray(omega, float)

    # -- sizes -------------------------------------------------------------
    @property
    def nx(self) -> int:
        return self.A.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """(outputs, inputs)."""
        return self.D.shape

    @classmethod
    def static(cls, D) -> StateSpace:
        D = _mat(D, "D")
        return cls(np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D)

    # -- evaluation ----------------------------------------------------------
    def __call__(self, s) -> np.ndarray:
        """G(s) = C (sI − A)⁻¹ B + D at one complex s (a linear solve)."""
        if self.nx == 0:
            return self.D.astype(complex)
        X = np.linalg.solve(s * np.eye(self.nx) - self.A, self.B.astype(complex))
        return self.C @ X + self.D

    def freqresp(self, omega) -> np.ndarray:
        """G(jω) (continuous) or G(e^{jωΔt}) (discrete) for each ω (rad/s):
        array (len(ω), outputs, inputs).

        Uses a Hessenberg reduction of A once, then one solve per frequency."""
        omega = np.atleast_1d(np.asarray(omega, float))
        pts = self._points(omega)
        out = np.empty((omega.size,) + self.shape, complex)
        if self.nx == 0:
            out[:] = self.D
            return out
        Hs, Z = scipy.linalg.hessenberg(self.A, calc_q=True)
        Bz, Cz = Z.T @ self.B, self.C @ Z
        I = np.eye(self.nx)
        for k, p in enumerate(pts):
            out[k] = Cz @ np.linalg.solve(p * I - Hs, Bz) + self.D
        return out

    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A) if self.nx else np.zeros(0, complex)

    def is_stable(self, margin: float = 0.0) -> bool:
        """All poles with Re < −margin (open left half plane)."""
        p = self.poles()
        return bool(np.all(p.real < -margin)) if p.size else True

    # -- algebra -------------------------------------------------------------
    def __mul__(self, k: float) -> StateSpace:
        return self._like(self.A, self.B, k * self.C, k * self.D)

    __rmul__ = __mul__

    def __add__(self, other: StateSpace) -> StateSpace:
        return parallel([self, other])

    def sub(self, rows, cols) -> StateSpace:
        """The subsystem from inputs ``cols`` to outputs ``rows`` (index arrays or slices)."""
        return self._like(self.A, self.B[:, cols], self.C[rows, :], self.D[rows][:, cols])

    def minreal(self, tol: float = 1e-10) -> StateSpace:
        """A minimal realization: remove uncontrollable, then unobservable
        states by orthogonal staircase reduction (see :func:`_controllable_part`)."""
        A, B, C = _controllable_part(self.A, self.B, self.C, tol)
        At, Ct, Bt = _controllable_part(A.T, C.T, B.T, tol)
        return self._like(At.T, Bt.T, Ct.T, self.D)

    def discretize(self, dt: float, method: str = "tustin") -> DiscreteStateSpace:
        """x_{k+1} = Ad x_k + Bd u_k, y_k = Cd x_k + Dd u_k.

        ``tustin``: s = (2/Δt)(z − 1)/(z + 1) (bilinear; maps the open left half
        plane onto the open unit disk, so a stable controller stays stable, and
        G_d(e^{jωΔt}) = G(j (2/Δt) tan(ωΔt/2))). ``zoh``: exact for inputs held
        constant over each sample (matrix exponential).
        """
        if not (np.isfinite(dt) and dt > 0):
            raise InputValueError(f"sample time must be > 0 s, got {dt!r}")
        n = self.nx
        if n == 0:
            return DiscreteStateSpace(self.A, self.B, self.C, self.D, dt)
        if method == "tustin":
            I = np.eye(n)
            M = I - 0.5 * dt * self.A
            Minv = np.linalg.inv(M)
            Ad = Minv @ (I + 0.5 * dt * self.A)
            Bd = dt * Minv @ self.B
            Cd = self.C @ Minv
            Dd = self.D + 0.5 * dt * self.C @ Minv @ self.B
            return DiscreteStateSpace(Ad, Bd, Cd, Dd, dt)
        if method == "zoh":
            m = self.B.shape[1]
            E = scipy.linalg.expm(np.block([[self.A, self.B], [np.zeros((m, n + m))]]) * dt)
            return DiscreteStateSpace(E[:n, :n], E[:n, n:], self.C, self.D, dt)
        raise InputValueError(f"unknown discretization method {method!r} (tustin, zoh)")

    def simulate(self, t, u, x0=None) -> np.ndarray:
        """Output y(t_k) for inputs sampled at uniform times t_k and
        interpolated linearly in between (exact first-order hold)."""
        t = np.asarray(t, float)
        u = np.asarray(u, float).reshape(t.size, -1)
        if t.size < 2:
            raise InputValueError("need at least two time samples")
        dt = t[1] - t[0]
        if not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0):
            raise InputValueError("time samples must be uniform")
        n, m = self.nx, u.shape[1]
        if m != self.B.shape[1]:
            raise InputValueError(f"input has {m} channels, the system {self.B.shape[1]}")
        y = u @ self.D.T
        if n == 0:
            return y
        big = np.zeros((n + 2 * m, n + 2 * m))
        big[:n, :n] = self.A * dt
        big[:n, n:n + m] = self.B * dt
        big[n:n + m, n + m:] = np.eye(m)
        E = scipy.linalg.expm(big)
        Phi, G1, G2 = E[:n, :n], E[:n, n:n + m], E[:n, n + m:]
        x = np.zeros(n) if x0 is None else np.asarray(x0, float)
        X = np.empty((t.size, n))
        X[0] = x
        du = np.diff(u, axis=0)
        for k in range(t.size - 1):
            x = Phi @ x + G1 @ u[k] + G2 @ du[k]
            X[k + 1] = x
        return y + X @ self.C.T


@dataclass(frozen=True)
class DiscreteStateSpace(StateSpace):
    """x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k, sample time dt (s).

    The algebra of :class:`StateSpace` with z for s: ``G(z)`` at one complex
    z, :meth:`freqresp` on the unit circle z = e^{jωΔt}, poles in the open
    unit disk for stability, :meth:`simulate` by the recursion."""
    dt: float

    def __post_init__(self):
        super().__post_init__()
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise InputValueError(f"sample time must be > 0 s, got {self.dt!r}")
        object.__setattr__(self, "dt", float(self.dt))

    def _like(self, A, B, C, D) -> DiscreteStateSpace:
        return DiscreteStateSpace(A, B, C, D, self.dt)

    def _points(self, omega) -> np.ndarray:
        return np.exp(1j * np.asarray(omega, float) * self.dt)

    @classmethod
    def static(cls, D, dt: float = 1e-3) -> DiscreteStateSpace:
        D = _mat(D, "D")
        return cls(np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D, dt)

    def is_stable(self, margin: float = 0.0) -> bool:
        """All poles with |z| < 1 − margin (open unit disk)."""
        p = self.poles()
        return bool(np.all(np.abs(p) < 1.0 - margin)) if p.size else True

    def discretize(self, dt: float, method: str = "tustin"):
        raise InputValueError("the system is already discrete-time")

    def simulate(self, t, u, x0=None) -> np.ndarray:
        """Output y_k for inputs u_k at the uniform sample times t_k (spacing dt)."""
        t = np.asarray(t, float)
        u = np.asarray(u, float).reshape(t.size, -1)
        if t.size < 2 or not np.allclose(np.diff(t), self.dt, rtol=1e-9, atol=0):
            raise InputValueError(f"time samples must be uniform with spacing dt = {self.dt} s")
        if u.shape[1] != self.B.shape[1]:
            raise InputValueError(f"input has {u.shape[1]} channels, the system {self.B.shape[1]}")
        y = u @ self.D.T
        if self.nx == 0:
            return y
        Bu = u @ self.B.T
        X = np.empty((t.size, self.nx))
        x = np.zeros(self.nx) if x0 is None else np.asarray(x0, float)
        A = self.A
        for k in range(t.size):
            X[k] = x
            x = A @ x + Bu[k]
        return y + X @ self.C.T

    def bilinear_equivalent(self) -> StateSpace:
        """The continuous system G_c(s) = G(z) with z = (1 + s)/(1 − s)
        (Cayley transform, unit sample time): the unit circle maps onto the
        imaginary axis (z = e^{jθ} ↔ s = j tan(θ/2)), the unit disk onto the
        left half plane, so sup_θ σ_max(G(e^{jθ})) = ‖G_c‖∞ exactly. Needs
        I + A invertible (true for a stable system)::

            A_c = (I + A)⁻¹(A − I),  B_c = √2 (I + A)⁻¹ B,
            C_c = √2 C (I + A)⁻¹,   D_c = D − C (I + A)⁻¹ B.
        """
        n = self.nx
        if n == 0:
            return StateSpace.static(self.D)
        I = np.eye(n)
        M = I + self.A
        if np.linalg.cond(M) > 1e12:
            raise InputValueError("bilinear equivalent: the system has a pole at z = −1")
        MiB = np.linalg.solve(M, self.B)
        CMi = np.linalg.solve(M.T, self.C.T).T
        return StateSpace(np.linalg.solve(M, self.A - I), np.sqrt(2.0) * MiB, np.sqrt(2.0) * CMi,
                          self.D - self.C @ MiB)


def _same_domain(systems):
    kinds = {(type(g), getattr(g, "dt", None)) for g in systems}
    if len(kinds) > 1:
        raise InputValueError("cannot connect continuous and discrete systems, or discrete systems "
                              "of different sample times")


def parallel(systems, weights=None) -> StateSpace:
    """Σ wᵢ Gᵢ (same input and output sizes): block-diagonal A."""
    systems = list(systems)
    weights = np.ones(len(systems)) if weights is None else np.asarray(weights, float)
    if weights.shape != (len(systems),):
        raise InputValueError(f"parallel: {len(systems)} systems need {len(systems)} weights, "
                              f"got shape {weights.shape}")
    shape = systems[0].shape
    if any(g.shape != shape for g in systems):
        raise InputValueError("parallel: all systems must have the same input and output sizes")
    A = scipy.linalg.block_diag(*[g.A for g in systems]) if any(g.nx for g in systems) else np.zeros((0, 0))
    B = np.vstack([g.B for g in systems])
    C = np.hstack([w * g.C for g, w in zip(systems, weights, strict=True)])
    D = sum(w * g.D for g, w in zip(systems, weights, strict=True))
    _same_domain(systems)
    return systems[0]._like(A, B, C, D)


def lft(P: StateSpace, K: StateSpace, n_y: int, n_u: int) -> StateSpace:
    """Lower LFT: P with inputs (w, u) and outputs (z, y), the last ``n_u``
    inputs being u and the last ``n_y`` outputs y, closed by u = K y.
    Returns the map w → z with states (x_P, x_K). Raises
    :class:`InputValueError` if the loop is ill-posed (I − D_K D_yu singular)."""
    nz, nw = P.shape[0] - n_y, P.shape[1] - n_u
    if K.shape != (n_u, n_y):
        raise InputValueError(f"controller must be {n_u}×{n_y}, got {K.shape}")
    B1, B2 = P.B[:, :nw], P.B[:, nw:]
    C1, C2 = P.C[:nz], P.C[nz:]
    D11, D12, D21, D22 = P.D[:nz, :nw], P.D[:nz, nw:], P.D[nz:, :nw], P.D[nz:, nw:]
    Ak, Bk, Ck, Dk = K.A, K.B, K.C, K.D
    M = np.eye(n_u) - Dk @ D22
    if np.linalg.cond(M) > 1e12:
        raise InputValueError("ill-posed feedback loop: I − D_K D_yu is singular")
    R = np.linalg.inv(M)
    # u = R (Dk C2 x + Ck xk + Dk D21 w) ;  y = C2 x + D21 w + D22 u
    Ux = R @ Dk @ C2
    Uk = R @ Ck
    Uw = R @ Dk @ D21
    Yx, Yk, Yw = C2 + D22 @ Ux, D22 @ Uk, D21 + D22 @ Uw
    A = np.block([[P.A + B2 @ Ux, B2 @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    B = np.vstack([B1 + B2 @ Uw, Bk @ Yw])
    C = np.hstack([C1 + D12 @ Ux, D12 @ Uk])
    D = D11 + D12 @ Uw
    _same_domain([P, K])
    return P._like(A, B, C, D)


def _controllable_part(A, B, C, tol):
    """Orthogonal staircase (Varga's controllability form): returns the
    controllable subsystem (A_c, B_c, C_c), same transfer function.

    At each step the SVD of the current "input" block decides the rank with
    the relative tolerance ``tol`` (relative to the norm of [A B])."""
    n = A.shape[0]
    if n == 0:
        return A, B, C
    scale = max(np.linalg.norm(A, 2), np.linalg.norm(B, 2), 1e-300)
    T = np.eye(n)
    At, Bt = A.copy(), B.copy()
    nc = 0                       # states found controllable so far
    inp = Bt                     # block driving the not-yet-classified states
    while nc < n:
        U, s, _ = np.linalg.svd(inp[nc:], full_matrices=True)
        r = int(np.sum(s > tol * scale))
        if r == 0:
            break
        Tk = np.eye(n)
        Tk[nc:, nc:] = U
        At = Tk.T @ At @ Tk
        Bt = Tk.T @ Bt
        T = T @ Tk
        prev = nc
        nc += r
        inp = At[:, prev:nc]
    Ct = C @ T
    return At[:nc, :nc], Bt[:nc], Ct[:, :nc]
