"""Physical parameter sets θ, base parameters and least-squares identification.

The dynamics in actuated coordinates are linear in the standard inertial
parameters π of the tree (10 per body, Pinocchio's order, see
:mod:`prr_dyn.symbolic.tree`)::

    τ_a = H q̈_a + C q̇_a + G = Y(q, q̇_a, q̈_a) π            (2.7)

A :class:`ParameterSet` maps named physical parameters θ (each with a unit)
linearly onto π::

    π = E θ + π_fixed,     so   τ_a = (Y E) θ + Y π_fixed  =  Y_θ θ + τ_fixed

Sets provided (all in SI units):

* :func:`full_set`: θ = π, 10 per body ([kg, kg m ×3, kg m² ×6]).
* :func:`mass_set`: masses with the geometry known: a body's centre of mass
  and its rotational inertia per unit mass are fixed, so its π is its mass
  times a known vector; bodies in one group share one mass (kg).
* :func:`thesis_set`: the thesis's θ = (m_platform, m_link, m_bracket) of the
  P-R-R (ch. 5, (5.1)-(5.10)): the three branches share the link and the
  bracket masses. Bodies are found by the link names ``platform``,
  ``link_1..3``, ``bracket_1..3``.
* :func:`payload_set`: a payload, mass (kg) at a point of a named link,
  optionally with its rotational inertia scaled with the mass; *additive*
  (π_fixed = 0): combine it with a base set, ``thesis_set(m) + payload_set(m, ...)``.
* :func:`~prr_dyn.identification.friction.friction_set`: the drives' linear
  friction coefficients (b, F_c, F_s) per actuated joint or shared
  (N s/m | N m s/rad, N | N m); additive, the friction map φ = F θ of
  :mod:`prr_dyn.identification.friction`: τ_a = Y_π(E θ + π_fixed) + Φ(q̇_a) F θ.

Link inertias are read from the URDF's ``<inertial>`` elements (Pinocchio
merges links joined by fixed joints into one body, so the per-link data are
not in the ``pin.Model``) and moved into the frame of the body's joint.

:func:`base_parameters` finds the identifiable combinations of π by a
rank-revealing (column-pivoted) QR of a regressor stacked over random
states; :func:`identify` solves the least-squares problem for θ and reports
the condition number of the stacked regressor Y_θ.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from prr_dyn.errors import InputValueError
from prr_dyn.model.build import body_name
from prr_dyn.model.state import as_vector

from .friction import FrictionMap, friction_set

__all__ = ["ParameterSet", "BaseParameters", "Identification", "full_set", "mass_set",
           "thesis_set", "payload_set", "friction_set", "link_inertia", "base_parameters", "identify",
           "stacked_regressor", "stacked_velocities", "PI_NAMES", "PI_UNITS"]

#: Names and units of the 10 inertial parameters of one body (inertia about
#: the origin of the body's joint frame).
PI_NAMES = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
PI_UNITS = ("kg", "kg m", "kg m", "kg m", "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2", "kg m^2")

#: Thesis groups of the P-R-R (ch. 5): parameter → links sharing it.
THESIS_GROUPS = {"m_platform": ("platform",),
                 "m_link": ("link_1", "link_2", "link_3"),
                 "m_bracket": ("bracket_1", "bracket_2", "bracket_3")}

#: Nominal masses of one group must agree to this relative tolerance.
SHARED_MASS_RTOL = 1e-9


@dataclass(frozen=True)
class ParameterSet:
    """π = E θ + π_fixed, and the drives' friction φ = F θ.

    names, units : tuple of str (one per θ entry)
    E : (n_pi, p) array; pi_fixed : (n_pi,) array; nominal : (p,) array
    (θ of the loaded model, so that ``pi(nominal)`` is the model's π, for
    base sets); friction : a :class:`~prr_dyn.identification.friction.FrictionMap`
    (F, 3n × p, with the basis's v_s and ε) or None (no friction columns).
    The actuated dynamics (2.7) with drive friction are then

        τ_a = Y_π (E θ + π_fixed) + Φ(q̇_a) F θ = Y_θ θ + τ_fixed.
    """
    names: tuple
    units: tuple
    E: np.ndarray
    pi_fixed: np.ndarray
    nominal: np.ndarray
    friction: FrictionMap | None = None

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def has_friction(self) -> bool:
        """Whether some θ entry sets a friction coefficient."""
        return self.friction is not None and self.friction.columns.size > 0

    def pi(self, theta) -> np.ndarray:
        """π (n_pi,) of the parameters θ (p,)."""
        theta = as_vector(theta, self.size, "theta")
        return self.E @ theta + self.pi_fixed

    def friction_coefficients(self, theta) -> np.ndarray:
        """φ = F θ as (n, 3): [b, F_c, F_s] per actuated joint (zeros (0, 3)
        without friction columns)."""
        theta = as_vector(theta, self.size, "theta")
        if self.friction is None:
            return np.zeros((0, 3))
        return (self.friction.F @ theta).reshape(-1, 3)

    def regressor(self, Y, v=None) -> np.ndarray:
        """Y_θ = Y E + Φ(v) F for a π-regressor Y (…, n_pi) and the actuated
        velocities v (n,) of that state, or (N, n) of N stacked states
        (rows of Y: n per state, in order); ``v`` is needed iff the set has
        friction columns."""
        Y = np.asarray(Y, float)
        if Y.shape[-1] != self.E.shape[0]:
            raise InputValueError(f"regressor has {Y.shape[-1]} columns, the parameter set maps "
                                  f"onto {self.E.shape[0]} inertial parameters")
        out = Y @ self.E
        if self.has_friction:
            if v is None:
                raise InputValueError(f"parameters {list(self.names)} include friction: the "
                                      "regressor needs the actuated velocities v")
            Yf = self.friction.regressor(v)
            if Yf.shape != out.shape:
                raise InputValueError(f"velocities give {Yf.shape[0]} friction rows, the regressor "
                                      f"has {out.shape[0]} rows")
            out = out + Yf
        return out

    def fixed_torque(self, Y) -> np.ndarray:
        """τ_fixed = Y π_fixed: the part of τ that θ does not change."""
        return np.asarray(Y, float) @ self.pi_fixed

    def __add__(self, other: "ParameterSet") -> "ParameterSet":
        """Concatenate θ = (θ_self, θ_other): E = [E_self E_other],
        π_fixed = π_fixed,self + π_fixed,other (other is usually additive),
        F = [F_self F_other] (zeros where a set has no friction)."""
        if self.E.shape[0] != other.E.shape[0]:
            raise InputValueError("parameter sets of different models cannot be combined")
        if np.any(self.pi_fixed) and np.any(other.pi_fixed):
            raise InputValueError("both parameter sets carry the rest of the model (π_fixed ≠ 0): "
                                  "combine one base set with additive sets (payload_set) only; "
                                  "put all groups of masses into one mass_set")
        clash = set(self.names) & set(other.names)
        if clash:
            raise InputValueError(f"parameter names {sorted(clash)} occur in both sets")
        fa, fb = self.friction, other.friction
        if fa is None and fb is None:
            friction = None
        else:
            friction = (fa or FrictionMap.zeros(fb, self.size)).hstack(fb or FrictionMap.zeros(fa, other.size))
        return ParameterSet(self.names + other.names, self.units + other.units,
                            np.hstack([self.E, other.E]), self.pi_fixed + other.pi_fixed,
                            np.concatenate([self.nominal, other.nominal]), friction)

    def describe(self) -> str:
        return "\n".join(f"theta[{k}] {n} [{u}] nominal {v:.6g}"
                         for k, (n, u, v) in enumerate(zip(self.names, self.units, self.nominal)))


def _pi0(model) -> np.ndarray:
    return np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)])


def full_set(mech) -> ParameterSet:
    """All 10 inertial parameters per body: θ = π (names ``<link>.<param>``)."""
    model = mech.model
    names, units = [], []
    for j in range(1, model.njoints):
        body = body_name(model, j)
        names += [f"{body}.{p}" for p in PI_NAMES]
        units += list(PI_UNITS)
    n_pi = 10 * (model.njoints - 1)
    return ParameterSet(tuple(names), tuple(units), np.eye(n_pi), np.zeros(n_pi), _pi0(model))


def link_inertia(mech, link: str) -> tuple[int, pin.Inertia]:
    """(joint index, inertia of ``link`` alone in that joint's frame), from
    the URDF ``<inertial>`` (kg, m, kg m²). A link without one has zero inertia."""
    model = mech.model
    if not model.existFrame(link, pin.FrameType.BODY):
        bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        raise InputValueError(f"{mech.name}: no link named {link!r} (links: {bodies})")
    frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
    li = mech.description.inertials.get(link)
    if li is None:
        return frame.parentJoint, pin.Inertia.Zero()
    inertia = pin.Inertia(li.mass, li.com, li.rotation @ li.inertia @ li.rotation.T)
    return frame.parentJoint, frame.placement.act(inertia)


def mass_set(mech, groups: dict) -> ParameterSet:
    """Masses with known geometry: ``groups`` maps a parameter name to the
    links whose mass it is (all links of a group must have the same nominal
    mass). π of each listed link = mass × (its nominal π / nominal mass);
    everything else is in π_fixed."""
    model = mech.model
    pi0 = _pi0(model)
    n_pi = pi0.size
    E = np.zeros((n_pi, len(groups)))
    nominal = np.zeros(len(groups))
    seen = set()
    for k, (name, links) in enumerate(groups.items()):
        if isinstance(links, str):
            links = (links,)
        if not links:
            raise InputValueError(f"parameter {name!r} names no link")
        masses = []
        for link in links:
            if link in seen:
                raise InputValueError(f"link {link!r} appears in two parameter groups")
            seen.add(link)
            j, inertia = link_inertia(mech, link)
            if inertia.mass <= 0:
                raise InputValueError(f"{mech.name}: link {link!r} has no mass: it cannot be "
                                      "parametrized by its mass")
            masses.append(inertia.mass)
            E[10 * (j - 1):10 * j, k] += inertia.toDynamicParameters() / inertia.mass
        if max(masses) - min(masses) > SHARED_MASS_RTOL * max(masses):
            raise InputValueError(f"parameter {name!r}: links {list(links)} have different "
                                  f"nominal masses {masses} kg and cannot share one mass")
        nominal[k] = masses[0]
    return ParameterSet(tuple(groups), ("kg",) * len(groups), E, pi0 - E @ nominal, nominal)


def thesis_set(mech) -> ParameterSet:
    """θ = (m_platform, m_link, m_bracket) [kg] of the P-R-R (ch. 5): masses
    of the platform, of each intermediate link and of each bracket, the
    three branches sharing link and bracket masses; geometry known."""
    return mass_set(mech, THESIS_GROUPS)


def payload_set(mech, link: str, point, *, mass: float = 1.0, inertia=None,
                name: str = "m_payload") -> ParameterSet:
    """A payload of mass θ (kg) with its centre of mass at ``point`` (m, in
    ``link``'s frame) and, optionally, rotational inertia ``inertia`` (3×3,
    kg m², about its centre, at the nominal ``mass``; scaled with the mass).
    Additive: π_fixed = 0, so it adds to the tree's own π."""
    model = mech.model
    if not model.existFrame(link, pin.FrameType.BODY):
        raise InputValueError(f"{mech.name}: no link named {link!r}")
    point = as_vector(point, 3, "point")
    if not (np.isfinite(mass) and mass > 0):
        raise InputValueError(f"payload mass must be > 0 kg, got {mass!r}")
    I = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, float)
    if I.shape != (3, 3) or not np.all(np.isfinite(I)) or not np.allclose(I, I.T) \
            or np.linalg.eigvalsh(0.5 * (I + I.T))[0] < -1e-15:
        raise InputValueError("payload inertia must be a symmetric positive semidefinite 3×3 matrix")
    frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
    unit = frame.placement.act(pin.Inertia(1.0, point, I / mass))
    n_pi = 10 * (model.njoints - 1)
    E = np.zeros((n_pi, 1))
    j = frame.parentJoint
    E[10 * (j - 1):10 * j, 0] = unit.toDynamicParameters()
    return ParameterSet((name,), ("kg",), E, np.zeros(n_pi), np.array([float(mass)]))


# --------------------------------------------------------------------------
# stacked regressors, base parameters, identification
# --------------------------------------------------------------------------

def stacked_regressor(mech, n_states: int = 50, seed: int = 0, regressor=None,
                      acceleration_scale: float = 5.0, friction=None):
    """(W, τ): π-regressors and torques at ``n_states`` random consistent
    states (q̈_a ~ N(0, ``acceleration_scale``)), stacked row-wise:
    W (n_states n, n_pi), τ (n_states n,). ``friction`` (a
    :class:`~prr_dyn.model.friction.DriveFriction`, N | N m) adds the drive
    friction f(q̇_a) of that state to τ: the torques of a plant with friction;
    the states' velocities are :func:`stacked_velocities` (same seed).

    ``regressor(state, qdd_a) -> Y`` defaults to the Pinocchio path
    Tᵀ computeJointTorqueRegressor(q, T q̇_a, T q̈_a + Ṫ q̇_a).
    """
    from prr_dyn.model.properties import sample_states
    from prr_dyn.model.state import inverse_dynamics
    if n_states < 1:
        raise InputValueError(f"n_states must be >= 1, got {n_states}")
    if regressor is None:
        data = mech.model.createData()

        def regressor(s, qdd):
            a = s.T @ qdd + s.Tdot @ s.v_a
            return s.T.T @ pin.computeJointTorqueRegressor(mech.model, data, s.q, s.v, a)
    states, _ = sample_states(mech, n_states, seed)
    rng = np.random.default_rng(seed + 1)
    W, tau = [], []
    for s in states:
        qdd = rng.normal(size=mech.n) * acceleration_scale
        W.append(np.asarray(regressor(s, qdd), float))
        tau.append(inverse_dynamics(s, qdd) + (0.0 if friction is None else friction.force(s.v_a)))
    return np.vstack(W), np.concatenate(tau)


def stacked_velocities(mech, n_states: int = 50, seed: int = 0) -> np.ndarray:
    """The actuated velocities q̇_a (n_states, n) (m/s | rad/s) of the states
    of :func:`stacked_regressor` with the same ``seed``: the ``v`` of
    :func:`identify` for a parameter set with friction."""
    from prr_dyn.model.properties import sample_states
    states, _ = sample_states(mech, n_states, seed)
    return np.array([s.v_a for s in states])


@dataclass(frozen=True)
class BaseParameters:
    """Identifiable combinations π_b = B π (r of them) with W π = W[:, independent] π_b.

    independent : indices of the r π columns kept (column-pivoted QR order)
    B : (r, n_pi) map from π; names : description of each combination
    rank : r; singular_ratio : |R_rr| / |R_00| of the last kept pivot
    """
    independent: np.ndarray
    B: np.ndarray
    names: tuple
    rank: int
    singular_ratio: float

    def of(self, pi) -> np.ndarray:
        return self.B @ np.asarray(pi, float)

    def regressor(self, Y) -> np.ndarray:
        """Y_b = Y[:, independent], so that Y π = Y_b π_b."""
        return np.asarray(Y, float)[..., self.independent]


def base_parameters(W, names=None, tol: float = 1e-9) -> BaseParameters:
    """Base parameters from a stacked regressor W (rows × n_pi), e.g.
    :func:`stacked_regressor`. Column-pivoted QR W P = Q R; the rank r counts
    pivots |R_kk| > ``tol``·|R_00| (columns scaled to unit norm first, so
    that kg and kg m² columns compare). With R = [R11 R12] (r rows),
    β = R11⁻¹ R12 and π_b = π_indep + β π_dep."""
    W = np.asarray(W, float)
    if W.ndim != 2 or not np.all(np.isfinite(W)):
        raise InputValueError("W must be a finite 2-D array (rows × n_pi)")
    n_pi = W.shape[1]
    names = tuple(names) if names is not None else tuple(f"pi[{k}]" for k in range(n_pi))
    scale = np.linalg.norm(W, axis=0)
    scale[scale == 0] = 1.0
    Ws = W / scale
    import scipy.linalg           # lazily: over 0.5 s to import, needed only here
    _, R, P = scipy.linalg.qr(Ws, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    r = int(np.sum(d > tol * d[0])) if d.size and d[0] > 0 else 0
    if r == 0:
        raise InputValueError("the regressor is zero: no parameter is identifiable")
    ind, dep = P[:r], P[r:]
    beta_s = scipy.linalg.solve_triangular(R[:r, :r], R[:r, r:])   # in scaled columns
    beta = beta_s * scale[dep][None, :] / scale[ind][:, None]
    B = np.zeros((r, n_pi))
    B[np.arange(r), ind] = 1.0
    B[:, dep] = beta
    labels = []
    for k in range(r):
        terms = [names[ind[k]]] + [f"{beta[k, l]:+.6g}*{names[dep[l]]}" for l in range(len(dep))
                                   if abs(beta[k, l]) > 1e-12]
        labels.append(" ".join(terms))
    return BaseParameters(np.asarray(ind), B, tuple(labels), r, float(d[r - 1] / d[0]))


@dataclass(frozen=True)
class Identification:
    """θ̂, the condition number of the stacked Y_θ (2-norm, and after scaling
    its columns to unit norm), the RMS torque residual (N | N m) and the rank."""
    theta: np.ndarray
    condition_number: float
    scaled_condition_number: float
    residual_rms: float
    rank: int


def identify(pset: ParameterSet, W, tau, rcond: float = 1e-10, v=None) -> Identification:
    """Least-squares θ̂ from stacked π-regressors W (rows × n_pi) and torques τ:
    min ‖Y_θ θ − (τ − W π_fixed)‖₂ with Y_θ = W E + Φ(v) F
    (:meth:`ParameterSet.regressor`; ``v`` (N, n), the actuated velocities
    of the N stacked states, needed iff the set has friction columns).
    Raises :class:`InputValueError` if Y_θ is rank deficient (θ not
    identifiable from these samples)."""
    W, tau = np.asarray(W, float), np.asarray(tau, float).ravel()
    if W.ndim != 2 or W.shape[0] != tau.size:
        raise InputValueError(f"W has shape {W.shape} but tau has {tau.size} entries")
    if not (np.all(np.isfinite(W)) and np.all(np.isfinite(tau))):
        raise InputValueError("W or tau holds NaN or inf")
    A = pset.regressor(W, v)
    b = tau - pset.fixed_torque(W)
    s = np.linalg.svd(A, compute_uv=False)
    rank = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
    if rank < pset.size:
        raise InputValueError(f"parameters {list(pset.names)} are not identifiable from these "
                              f"samples: rank {rank} < {pset.size} (condition number "
                              f"{s[0] / max(s[-1], 1e-300):.3g})")
    theta, *_ = np.linalg.lstsq(A, b, rcond=None)
    cs = np.linalg.norm(A, axis=0)
    scaled = np.linalg.cond(A / np.where(cs > 0, cs, 1.0))
    res = A @ theta - b
    return Identification(theta, float(s[0] / s[-1]), float(scaled),
                          float(np.sqrt(np.mean(res ** 2))), rank)
