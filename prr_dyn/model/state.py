"""One consistent state of a closed chain and the dynamics in actuated
coordinates (thesis ch. 2, natural orthogonal complement).

A :class:`State` is built from the actuated coordinates q_a (m or rad) and
velocities q̇_a (m/s or rad/s). Construction solves the closure once
(:func:`prr_dyn.model.closure.solve`) and evaluates, at that (q, v):

    T  = ∂q/∂q_a = [I; −K_p⁺K_a]          (twist-shaping matrix, KT = 0)
    Ṫ  : K_p Ṫ_p = −K̇ T,  Ṫ_a = 0
    H  = Tᵀ M T                                 (2.8)
    C  = Tᵀ (M Ṫ + C_tree T)                    (2.9)
    G  = Tᵀ g                                   (2.7)

with M, C_tree and g the tree's mass matrix (``crba``), Coriolis matrix
(``computeCoriolisMatrix``, for which Ṁ = C_tree + C_treeᵀ) and generalized
gravity. (2.9)'s angular-velocity-dyad term TᵀWMT is contained in
TᵀC_tree T. Then Ḣ − 2C = TᵀṀT + ṪᵀMT + TᵀMṪ − 2TᵀMṪ − 2TᵀC_treeT is
skew-symmetric (property (i) of ch. 2): :mod:`prr_dyn.model.properties` checks it
numerically against finite differences.

Units: H in kg (prismatic rows/columns) or kg·m² (revolute), forces in N,
torques in N·m, T dimensionless or m/rad or rad/m.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from prr_dyn.errors import InputValueError, SingularConfiguration
from prr_dyn.model import closure

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from prr_dyn.model.mechanism import Mechanism


def as_vector(x: ArrayLike, n: int, name: str) -> np.ndarray:
    """``x`` as a float vector of length ``n``; :class:`InputValueError` on a
    wrong shape, NaN or inf."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputValueError(f"{name} must be a vector of {n} numbers, got {x!r}") from None
    if a.shape != (n,):
        raise InputValueError(f"{name} must have shape ({n},), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputValueError(f"{name} holds NaN or inf: {a}")
    return a


class State:
    """Consistent state (q, v) of a mechanism with the model queries at it.

    Construction solves the loop closure Φ(q_a, q_p) = 0 for the passive
    coordinates (Newton, warm-started) and evaluates T, Ṫ, H (2.8), C (2.9)
    and G at that configuration. Usually built by
    ``mech.state(q_a, v_a, q_guess, backend=...)``.

    Parameters
    ----------
    mech : Mechanism
        The mechanism (:func:`prr_dyn.load`).
    q_a : array_like, shape (n,)
        Actuated coordinates (m for prismatic, rad for revolute joints).
    v_a : array_like, shape (n,), optional
        Actuated velocities (m/s | rad/s); default zero.
    q_guess : array_like, shape (nq,), optional
        Full configuration that warm-starts the closure solve; default the
        mechanism's neutral configuration (the assembly branch).

    Attributes
    ----------
    q_a, v_a : numpy.ndarray, shape (n,)
        Actuated coordinates (m | rad) and velocities (m/s | rad/s).
    q, v : numpy.ndarray, shapes (nq,), (nv,)
        Full tree configuration and velocity, Φ(q) = 0, K v = 0.
    K, Kdot : numpy.ndarray, shape (rows, nv)
        Constraint Jacobian and its time derivative.
    T, Tdot : numpy.ndarray, shape (nv, n)
        Twist-shaping matrix ∂q/∂q_a (1 | m/rad | rad/m) and its time
        derivative (per s).
    M, C_tree, g_tree : numpy.ndarray
        Tree mass matrix, Coriolis matrix and generalized gravity.
    H, C, G : numpy.ndarray, shapes (n, n), (n, n), (n,)
        Inertia (2.8) (kg | kg·m | kg·m²), Coriolis (2.9)
        (kg/s | kg·m/s | kg·m²/s) and gravity (N | N·m) in actuated
        coordinates.
    singularity : float
        Homogenized inverse condition number of K_p (1 = best, 0 = singular).
    backend : str
        "pinocchio", "compiled" or "vm" (CasADi's virtual machine).

    Raises
    ------
    InputValueError
        ``q_a``, ``v_a`` or ``q_guess`` has the wrong shape or holds NaN or
        inf, or H, C or G is not finite (data out of floating-point range).
    ClosureError
        The loops do not close at ``q_a``.
    SingularConfiguration
        The passive coordinates are not locally determined by ``q_a``.

    Notes
    -----
    ``State(mech, ...)`` is the Pinocchio path, the reference
    (:mod:`prr_dyn.model.backend`); the compiled path
    (:class:`prr_dyn.symbolic.queries.CompiledQueries`) gives the same
    attributes, computing K, K̇, M, C_tree, g_tree and ``singularity`` with
    Pinocchio on first access.
    """

    backend = "pinocchio"
    mechanism: Mechanism
    q_a: np.ndarray
    v_a: np.ndarray
    q: np.ndarray
    v: np.ndarray

    def __init__(self, mech: Mechanism, q_a: ArrayLike, v_a: ArrayLike | None = None,
                 q_guess: ArrayLike | None = None) -> None:
        n, model = mech.n, mech.model
        self.mechanism = mech
        self.q_a = as_vector(q_a, n, "q_a")
        self.v_a = np.zeros(n) if v_a is None else as_vector(v_a, n, "v_a")
        if q_guess is not None:
            q_guess = as_vector(q_guess, model.nq, "q_guess")
        self.q = closure.solve(mech, mech.data, self.q_a, q_guess)
        self.K = constraint_jacobian(mech, self.q)
        self.singularity = closure.check_regular(mech, self.K, self.q_a)
        self.T = twist_shaping_matrix(mech, self.K)
        self.v = self.T @ self.v_a
        self.Kdot = constraint_rate(mech, self.q, self.v)
        self.Tdot = twist_shaping_derivative(mech, self.K, self.Kdot, self.T, self.v_a)
        self.M, self.C_tree, self.g_tree = tree_terms(mech, self.q, self.v)
        MT = self.M @ self.T
        self.H = self.T.T @ MT  # not symmetrized: its symmetry is a checked property
        self.C = self.T.T @ (self.M @ self.Tdot + self.C_tree @ self.T)
        self.G = self.T.T @ self.g_tree
        self._check_finite()

    def _check_finite(self) -> None:
        if not (np.all(np.isfinite(self.H)) and np.all(np.isfinite(self.C)) and np.all(np.isfinite(self.G))):
            raise InputValueError(f"{self.mechanism.name}: H, C or G is not finite at q_a={self.q_a}, "
                                  f"v_a={self.v_a} (velocity or inertia out of floating-point range)")

    def __getattr__(self, name: str) -> Any:
        # only reached for attributes not yet computed (a compiled-path state)
        fill = _LAZY.get(name)
        if fill is None or "q" not in self.__dict__:
            raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}")
        self.__dict__.update(fill(self))
        return self.__dict__[name]

    def __repr__(self) -> str:
        return f"State(q_a={self.q_a}, v_a={self.v_a})"


def constraint_jacobian(mech: Mechanism, q: np.ndarray) -> np.ndarray:
    """K at q (rows × nv), by Pinocchio (:func:`prr_dyn.model.closure.jacobian`)."""
    pin.computeJointJacobians(mech.model, mech.data, q)
    pin.updateFramePlacements(mech.model, mech.data)
    return closure.jacobian(mech, mech.data)


def constraint_rate(mech: Mechanism, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """K̇ at (q, v), by Pinocchio (:func:`prr_dyn.model.closure.jacobian_time_variation`)."""
    pin.computeJointJacobiansTimeVariation(mech.model, mech.data, q, v)
    pin.updateFramePlacements(mech.model, mech.data)
    return closure.jacobian_time_variation(mech, mech.data)


def tree_terms(mech: Mechanism, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tree mass matrix M (symmetric), Coriolis matrix C_tree (Ṁ = C_tree + C_treeᵀ)
    and generalized gravity g at (q, v), by Pinocchio."""
    model, data = mech.model, mech.data
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    return (M, pin.computeCoriolisMatrix(model, data, q, v).copy(),
            pin.computeGeneralizedGravity(model, data, q).copy())


def _lazy_K(s: State) -> dict[str, Any]:
    K = constraint_jacobian(s.mechanism, s.q)
    return {"K": K, "singularity": closure.homogenized_inverse_condition(s.mechanism, K[:, s.mechanism.idx_p])}


def _lazy_tree(s: State) -> dict[str, Any]:
    return dict(zip(("M", "C_tree", "g_tree"), tree_terms(s.mechanism, s.q, s.v), strict=True))


#: attribute → function of the state giving it (and its companions), for
#: the attributes the compiled path leaves to first access
_LAZY: dict[str, Callable[[State], dict[str, Any]]] = {"K": _lazy_K, "singularity": _lazy_K,
         "Kdot": lambda s: {"Kdot": constraint_rate(s.mechanism, s.q, s.v)},
         "M": _lazy_tree, "C_tree": _lazy_tree, "g_tree": _lazy_tree}


def twist_shaping_matrix(mech: Mechanism, K: np.ndarray) -> np.ndarray:
    """T = ∂q/∂q_a with T_a = I, T_p = −K_p⁺ K_a (nv × n), so that K T = 0."""
    T = np.zeros((mech.model.nv, mech.n))
    T[mech.idx_a] = np.eye(mech.n)
    if mech.n_p:
        T[mech.idx_p] = -np.linalg.lstsq(K[:, mech.idx_p], K[:, mech.idx_a], rcond=None)[0]
    return T


def twist_shaping_derivative(mech: Mechanism, K: np.ndarray, Kdot: np.ndarray, T: np.ndarray,
                             v_a: np.ndarray) -> np.ndarray:
    """Ṫ along the motion with velocity v_a: Ṫ_a = 0, K_p Ṫ_p = −K̇ T.

    K̇ is the time derivative along v = T v_a, so Ṫ depends linearly on v_a.
    """
    Tdot = np.zeros_like(T)
    if mech.n_p:
        Tdot[mech.idx_p] = -np.linalg.lstsq(K[:, mech.idx_p], Kdot @ T, rcond=None)[0]
    return Tdot


def inverse_dynamics(state: State, qdd_a: ArrayLike) -> np.ndarray:
    """Actuator forces that give the actuated accelerations ``qdd_a``.

    τ_a = H q̈_a + C q̇_a + G (2.7), computed as Tᵀ·rnea(q, v, T q̈_a + Ṫ q̇_a),
    by the back end that built ``state``.

    Parameters
    ----------
    state : State
        The consistent state (``mech.state(q_a, v_a)``).
    qdd_a : array_like, shape (n,)
        Actuated accelerations (m/s² | rad/s²).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Actuator forces τ_a (N for prismatic, N·m for revolute joints).

    Raises
    ------
    InputValueError
        ``qdd_a`` has the wrong shape or holds NaN or inf.
    """
    mech = state.mechanism
    if state.backend != "pinocchio":
        return mech._queries.inverse_dynamics(state, qdd_a)
    qdd_a = as_vector(qdd_a, mech.n, "qdd_a")
    a = state.T @ qdd_a + state.Tdot @ state.v_a
    return state.T.T @ pin.rnea(mech.model, mech.data, state.q, state.v, a)


def bias_force(state: State) -> np.ndarray:
    """Bias force C q̇_a + G of (2.7): the inverse dynamics at q̈_a = 0.

    Parameters
    ----------
    state : State
        The consistent state.

    Returns
    -------
    numpy.ndarray, shape (n,)
        C q̇_a + G (N | N·m per actuated joint).
    """
    mech = state.mechanism
    if state.backend != "pinocchio":
        return mech._queries.bias_force(state)
    return state.T.T @ pin.rnea(mech.model, mech.data, state.q, state.v, state.Tdot @ state.v_a)


def forward_dynamics(state: State, tau_a: ArrayLike) -> np.ndarray:
    """Actuated accelerations under the actuator forces ``tau_a``.

    q̈_a = H⁻¹(τ_a − C q̇_a − G) (2.7), by a Cholesky solve (LDLᵀ on the
    compiled back end).

    Parameters
    ----------
    state : State
        The consistent state (``mech.state(q_a, v_a)``).
    tau_a : array_like, shape (n,)
        Actuator forces (N for prismatic, N·m for revolute joints).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Actuated accelerations q̈_a (m/s² | rad/s²).

    Raises
    ------
    InputValueError
        ``tau_a`` has the wrong shape or holds NaN or inf, or q̈_a overflows.
    SingularConfiguration
        H (2.8) is not positive definite at this state.
    """
    if state.backend != "pinocchio":
        return state.mechanism._queries.forward_dynamics(state, tau_a)
    tau_a = as_vector(tau_a, state.mechanism.n, "tau_a")
    try:
        L = np.linalg.cholesky(state.H)
    except np.linalg.LinAlgError:
        mech = state.mechanism
        raise SingularConfiguration(f"{mech.name}: H (2.8) is not positive definite at q_a={state.q_a} "
                                    f"of the actuated joints {list(mech.actuated_joints)}") from None
    with np.errstate(over="ignore", invalid="ignore"):       # checked just below
        rhs = tau_a - bias_force(state)
        qdd = np.linalg.solve(L.T, np.linalg.solve(L, rhs))
    if not np.all(np.isfinite(qdd)):
        raise InputValueError(f"forward dynamics overflows at q_a={state.q_a} for tau_a={tau_a}")
    return qdd
