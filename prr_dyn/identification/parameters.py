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
* :func:`mass_set`: masses with the geometry known; bodies in one group
  share one mass (kg). Two readings of "the geometry known":
  ``inertia="scaled"`` (default) fixes a body's centre of mass c and its
  rotational inertia *per unit mass*, so its whole π is its mass times a
  known vector (a uniform change of density); ``inertia="known"`` fixes c
  and the rotational inertia I_c about c itself, so θ is the mass at c:
  π_b = m (1, c, [c×]ᵀ[c×]) + (0, 0, I_c) (the parallel-axis term m[c×]ᵀ[c×]
  linear in m, I_c in π_fixed). Only the second represents a point mass
  added at c (a carried mass at the body's centre of mass) exactly.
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

:func:`base_parameters` (the identifiable combinations of π) and
:func:`identify` (least-squares θ̂) are in
:mod:`prr_dyn.identification.least_squares`, importable from here.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from prr_dyn.errors import InputValueError
from prr_dyn.model.build import body_name
from prr_dyn.model.state import as_vector

from .friction import FrictionMap, friction_set

# the least-squares part (its own module), importable from here beside the sets it serves
from .least_squares import (
    BaseParameters,
    Identification,
    base_parameters,
    identify,
    stacked_regressor,
    stacked_velocities,
)

__all__ = ["ParameterSet", "MASS_INERTIA", "BaseParameters", "Identification", "full_set", "mass_set",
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

    def __add__(self, other: ParameterSet) -> ParameterSet:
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
                         for k, (n, u, v) in enumerate(zip(self.names, self.units, self.nominal, strict=True)))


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


#: The ``inertia`` option of :func:`mass_set`: what stays fixed when a mass changes.
MASS_INERTIA = ("scaled", "known")


def mass_set(mech, groups: dict, inertia: str = "scaled") -> ParameterSet:
    """Masses with known geometry: ``groups`` maps a parameter name to the
    links whose mass it is (all links of a group must have the same nominal
    mass). ``inertia="scaled"``: π of each listed link = mass × (its nominal
    π / nominal mass); ``"known"``: π = mass × (π of a unit point mass at
    its centre of mass) + its rotational inertia about that centre
    (module docstring). Everything else is in π_fixed; the set's π at the
    nominal masses is the model's either way."""
    if inertia not in MASS_INERTIA:
        raise InputValueError(f"mass_set: inertia must be one of {list(MASS_INERTIA)}, got {inertia!r}")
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
            j, body = link_inertia(mech, link)
            if j == 0:
                raise InputValueError(f"{mech.name}: link {link!r} is fixed to the ground (it does "
                                      "not move): its mass has no effect on the dynamics")
            if body.mass <= 0:
                raise InputValueError(f"{mech.name}: link {link!r} has no mass: it cannot be "
                                      "parametrized by its mass")
            masses.append(body.mass)
            unit = body.toDynamicParameters() / body.mass if inertia == "scaled" else \
                pin.Inertia(1.0, body.lever, np.zeros((3, 3))).toDynamicParameters()
            E[10 * (j - 1):10 * j, k] += unit
        if max(masses) - min(masses) > SHARED_MASS_RTOL * max(masses):
            raise InputValueError(f"parameter {name!r}: links {list(links)} have different "
                                  f"nominal masses {masses} kg and cannot share one mass")
        nominal[k] = masses[0]
    return ParameterSet(tuple(groups), ("kg",) * len(groups), E, pi0 - E @ nominal, nominal)


def thesis_set(mech, inertia: str = "scaled") -> ParameterSet:
    """θ = (m_platform, m_link, m_bracket) [kg] of the P-R-R (ch. 5): masses
    of the platform, of each intermediate link and of each bracket, the
    three branches sharing link and bracket masses; geometry known
    (``inertia``: how, :func:`mass_set`)."""
    return mass_set(mech, THESIS_GROUPS, inertia)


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
    Ic = np.zeros((3, 3)) if inertia is None else np.asarray(inertia, float)
    if Ic.shape != (3, 3) or not np.all(np.isfinite(Ic)) or not np.allclose(Ic, Ic.T) \
            or np.linalg.eigvalsh(0.5 * (Ic + Ic.T))[0] < -1e-15:
        raise InputValueError("payload inertia must be a symmetric positive semidefinite 3×3 matrix")
    frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
    unit = frame.placement.act(pin.Inertia(1.0, point, Ic / mass))
    n_pi = 10 * (model.njoints - 1)
    E = np.zeros((n_pi, 1))
    j = frame.parentJoint
    E[10 * (j - 1):10 * j, 0] = unit.toDynamicParameters()
    return ParameterSet((name,), ("kg",), E, np.zeros(n_pi), np.array([float(mass)]))
