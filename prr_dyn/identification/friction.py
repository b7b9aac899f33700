"""Friction columns of a parameter set: how θ sets the drives' friction.

The drive friction of :mod:`prr_dyn.model.friction` is linear in its
coefficients φ_i = (b_i, F_c,i, F_s,i) of each actuated joint i,

    f_i(q̇_a,i) = Φ(q̇_a,i) φ_i,      Φ(v) = [v, s(1 − e), s e]

(s = tanh(v/ε), e = exp(−(v/v_s)²); v_s, ε declared, not estimated). A
parameter set carries a *friction map* F (3n × p) with φ = F θ, stacked
joint by joint (φ = [b_1, F_c,1, F_s,1, b_2, …]), so that the actuated
dynamics (2.7) with friction stay linear in θ:

    τ_a = Y_π(q, q̇_a, q̈_a) (E θ + π_fixed) + Φ(q̇_a) F θ,

Φ(q̇_a) the n × 3n block-diagonal matrix of the rows Φ(q̇_a,i).
:class:`FrictionMap` evaluates Φ(q̇_a) F on numpy arrays (one state or a
stack of states) and on CasADi symbols (the compiled laws) with the one
basis :func:`~prr_dyn.model.friction.friction_basis`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.model.friction import BASIS_NAMES, DriveFriction, friction_basis

if TYPE_CHECKING:
    from .parameters import ParameterSet

__all__ = ["FrictionMap", "friction_set", "FRICTION_PREFIXES"]

#: Name prefixes of the friction parameters (b, F_c, F_s), in basis order.
FRICTION_PREFIXES = ("b", "Fc", "Fs")


def _positive(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, float)
    a = np.full(n, float(a)) if a.ndim == 0 else a.copy()
    if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise InputValueError(f"friction map {name} must be {n} finite values > 0 (m/s | rad/s), "
                              f"got {x!r}")
    return a


@dataclass(frozen=True)
class FrictionMap:
    """φ = F θ: ``F`` (3n × p), rows (b, F_c, F_s) per actuated joint;
    ``stribeck_velocity`` v_s and ``smoothing`` ε (n,) (m/s | rad/s) of the
    basis (declared, not estimated)."""
    F: np.ndarray
    stribeck_velocity: np.ndarray
    smoothing: np.ndarray

    @classmethod
    def make(cls, F, stribeck_velocity, smoothing) -> FrictionMap:
        F = np.asarray(F, float)
        if F.ndim != 2 or F.shape[0] % 3 or not np.all(np.isfinite(F)):
            raise InputValueError(f"friction map F must be a finite (3n × p) array, got shape {F.shape}")
        n = F.shape[0] // 3
        return cls(F, _positive(stribeck_velocity, n, "stribeck_velocity"),
                   _positive(smoothing, n, "smoothing"))

    @classmethod
    def zeros(cls, like: FrictionMap, p: int) -> FrictionMap:
        """p columns without friction, with ``like``'s basis (to stack sets)."""
        return cls(np.zeros((like.F.shape[0], p)), like.stribeck_velocity, like.smoothing)

    @property
    def n(self) -> int:
        return self.F.shape[0] // 3

    @property
    def columns(self) -> np.ndarray:
        """Indices of the θ entries the map uses (nonzero columns of F)."""
        return np.flatnonzero(np.any(self.F != 0, axis=0))

    def hstack(self, other: FrictionMap) -> FrictionMap:
        """The map of θ = (θ_self, θ_other): F = [F_self F_other]; the two
        bases must agree (one v_s and ε per joint)."""
        if other.F.shape[0] != self.F.shape[0]:
            raise InputValueError(f"friction maps of {self.n} and {other.n} joints cannot be combined")
        if not (np.array_equal(self.stribeck_velocity, other.stribeck_velocity)
                and np.array_equal(self.smoothing, other.smoothing)):
            raise InputValueError("friction maps with different Stribeck or smoothing velocities "
                                  "cannot be combined")
        return FrictionMap(np.hstack([self.F, other.F]), self.stribeck_velocity, self.smoothing)

    def regressor(self, v):
        """Φ(v) F: (n × p) at one velocity v (n,) (m/s | rad/s), or
        (N n × p) at a stack v (N, n), the rows of state k first; a CasADi
        column v (n × 1) gives an (n × p) expression."""
        n, p = self.n, self.F.shape[1]
        if isinstance(v, (ca.SX, ca.MX)):
            B = friction_basis(v, ca.DM(self.stribeck_velocity), ca.DM(self.smoothing))
            return ca.vertcat(*[ca.mtimes(B[i, :], ca.DM(self.F[3 * i:3 * i + 3, :]))
                                for i in range(n)])
        v = np.asarray(v, float)
        if v.shape[-1:] != (n,) or v.ndim > 2:
            raise InputValueError(f"friction regressor: velocities must have shape (n,) or (N, n) "
                                  f"with n = {n}, got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise InputValueError("friction regressor: velocities hold NaN or inf")
        B = friction_basis(v, self.stribeck_velocity, self.smoothing)          # (…, n, 3)
        out = np.einsum("...ik,ikp->...ip", B, self.F.reshape(n, 3, p))
        return out if v.ndim == 1 else out.reshape(-1, p)

    def force(self, v, theta):
        """f = Φ(v) F θ (n,) (N | N m) at velocity v (n,)."""
        return self.regressor(v) @ np.asarray(theta, float)


def friction_set(mech, shared: bool = False, friction=None, terms=None) -> ParameterSet:
    """The linear drive-friction coefficients as parameters (additive: E = 0,
    π_fixed = 0; :mod:`prr_dyn.identification.friction`): per actuated joint
    ``b_<joint>`` (N s/m | N m s/rad), ``Fc_<joint>`` and ``Fs_<joint>``
    (N | N m), or with ``shared=True`` one ``b``, ``Fc``, ``Fs`` for all
    joints (all of the same kind, prismatic or revolute). ``friction``: a
    :class:`~prr_dyn.model.friction.DriveFriction` for the nominal values
    and the basis's v_s, ε; default the mechanism's declared
    ``drive_friction``, or none declared: zeros (and the default v_s, ε).
    ``terms``: which of the basis's terms ("viscous", "coulomb", "static")
    are parameters, default all three; ``"declared"``: those that
    ``friction`` declares on some joint (a coefficient > 0), e.g. viscous
    damping only: a term the plant does not have is not a parameter whose
    true value 0 sits on the projection's bound. Negative coefficients are
    refused (:class:`InputValueError`, naming the joint). Combine with a
    mass set: ``thesis_set(m) + friction_set(m)``."""
    from prr_dyn.model.mechanism import is_revolute

    from .parameters import SHARED_MASS_RTOL, ParameterSet
    n = mech.n
    joints = list(mech.actuated_joints)
    if friction is None:
        friction = getattr(mech, "drive_friction", None)
    if friction is None:
        friction = DriveFriction.none(n)
    if not isinstance(friction, DriveFriction):
        raise InputValueError(f"friction must be a DriveFriction or None, got {type(friction).__name__}")
    # re-checked here: a DriveFriction built without make() is not checked
    friction = DriveFriction.make(n, friction.viscous, friction.coulomb, friction.static,
                                  friction.stribeck_velocity, friction.smoothing, joints=joints)
    coef = friction.coefficients                                   # (n, 3)
    keep = _terms(terms, coef)
    rev = [is_revolute(mech.model, mech.model.getJointId(j)) for j in joints]
    unit = {True: ("N m s/rad", "N m", "N m"), False: ("N s/m", "N", "N")}
    if shared:
        if len(set(rev)) > 1:
            raise InputValueError(f"{mech.name}: actuated joints {joints} mix prismatic and revolute "
                                  "drives; shared friction parameters need one kind")
        for k, label in enumerate(BASIS_NAMES):
            if np.ptp(coef[:, k]) > SHARED_MASS_RTOL * max(np.abs(coef[:, k]).max(), 1e-300):
                raise InputValueError(f"{mech.name}: declared {label} friction differs between "
                                      f"joints {joints}: {coef[:, k].tolist()}; it cannot be shared")
        names = FRICTION_PREFIXES
        F, nominal, units = np.tile(np.eye(3), (n, 1)), coef[0].copy(), unit[rev[0]]
    else:
        names = tuple(f"{p}_{j}" for j in joints for p in FRICTION_PREFIXES)
        F, nominal = np.eye(3 * n), coef.ravel().copy()
        units = tuple(u for r in rev for u in unit[r])
    cols = [c for c in range(len(names)) if keep[c % 3]]        # columns in (b, F_c, F_s) order
    names, units = tuple(names[c] for c in cols), tuple(units[c] for c in cols)
    F, nominal = F[:, cols], nominal[cols]
    n_pi = 10 * (mech.model.njoints - 1)
    p = len(names)
    return ParameterSet(names, units, np.zeros((n_pi, p)), np.zeros(n_pi), nominal,
                        FrictionMap.make(F, friction.stribeck_velocity, friction.smoothing))


def _terms(terms, coef) -> np.ndarray:
    """(3,) bool: which of (viscous, Coulomb, static) :func:`friction_set` keeps."""
    if terms is None:
        return np.ones(3, bool)
    if isinstance(terms, str) and terms == "declared":
        keep = np.any(coef > 0, axis=0)
        if not keep.any():
            raise InputValueError("friction_set: terms='declared' but the friction declares no "
                                  "term (every coefficient is 0)")
        return keep
    terms = (terms,) if isinstance(terms, str) else tuple(terms)
    bad = [t for t in terms if t not in BASIS_NAMES]
    if bad or not terms:
        raise InputValueError(f"friction_set: terms must be 'declared' or a non-empty subset of "
                              f"{list(BASIS_NAMES)}, got {terms!r}")
    return np.array([b in terms for b in BASIS_NAMES])
