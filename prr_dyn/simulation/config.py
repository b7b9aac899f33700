"""What a simulated plant and its encoders are: :class:`PlantConfig`,
:class:`SensorConfig`, and the drive data they default to (the URDF's
transmissions and effort limits). The simulator
(:mod:`prr_dyn.simulation.simulator`) integrates them; named profiles
(:mod:`prr_dyn.simulation.plants`) build them.

SI units: m, rad, s, kg, N (N m for revolute joints).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.model.drive_lag import checked_lag
from prr_dyn.model.encoders import ENCODER_COUNTS, SCREW_LEAD, SensorConfig  # re-exported
from prr_dyn.model.friction import DriveFriction
from prr_dyn.model.state import as_vector

__all__ = ["PlantConfig", "SensorConfig", "SCREW_LEAD", "ENCODER_COUNTS", "drive_armature",
           "drive_damping", "urdf_force_limit"]

def urdf_force_limit(mech) -> np.ndarray:
    """Actuator force limits (N | N m) of the actuated joints: the URDF's
    ``<limit effort=...>`` (inf where it is 0, i.e. not given). Applied by
    the drive (clipping) for every controller alike. For the P-R-R the
    URDF's 4000 N is a choice (the thesis gives no amplifier limit): about
    1.5 times the largest feed-forward force H q̈_d + C q̇_d + G of any
    preset (``python scripts/tune_baselines.py --report-forces``: 2611 N on
    ch5-line), a 3.8 N m motor torque through the 6 mm screw."""
    lim = np.asarray(mech.model.effortLimit, float)[mech.idx_a]
    return np.where(lim > 0, lim, np.inf)


def drive_armature(mech) -> np.ndarray:
    """Reflected motor inertia per actuated joint from the URDF's
    transmissions (kg | kg m²), N²J_m of each drive."""
    return mech.drive_armature.copy()


def drive_damping(mech) -> np.ndarray:
    """Viscous damping per actuated joint from the URDF (joint ``<dynamics
    damping>`` + reflected ``<motorDamping>``), N s/m | N m s/rad."""
    return mech.drive_damping.copy()


# --------------------------------------------------------------------------
# configuration
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class PlantConfig:
    """What the simulated plant is.

    pi : inertial parameters (n_pi,) of the plant (default the URDF's);
    armature : (n,) reflected motor inertia per actuated joint (kg | kg m²);
    friction : :class:`~prr_dyn.model.friction.DriveFriction` of the n drives
        (its ``viscous`` part, N s/m | N m s/rad, is :attr:`damping`);
    force_limit : (n,) |τ_i| ≤ force_limit_i (N | N m), inf for none;
    delay : 0 or 1, samples of computation delay: with 1 the force computed
        from y_k is applied over [t_{k+1}, t_{k+2}), 0 over [t_0, t_1)
        (module docstring). The controllers are not told of it;
    drive_lag : the drives' current-loop time constant T_a (s, ≥ 0; 0 =
        none): a first-order lag between the force the drive receives (the
        clipped command, a sample late under ``delay`` 1) and the force it
        applies, discretized exactly at the sample rate
        (:mod:`prr_dyn.model.drive_lag`). The controllers are not told of it;
    geometry : the plant's geometric calibration errors γ (m, rad;
        :mod:`prr_dyn.model.geometry`), None for the URDF's geometry (γ = 0).
        The controllers' model keeps the nominal geometry.

    Every field is an input of the compiled step and loop: a new value never
    costs a compile.
    """
    pi: np.ndarray
    armature: np.ndarray
    friction: DriveFriction
    force_limit: np.ndarray
    delay: int = 0
    geometry: np.ndarray | None = None
    drive_lag: float = 0.0

    def __post_init__(self):
        if not isinstance(self.friction, DriveFriction):
            raise InputValueError(f"plant friction must be a DriveFriction, got {type(self.friction).__name__}")
        if self.friction.n != np.size(self.armature):
            raise InputValueError(f"plant friction is for {self.friction.n} drives, the armature for "
                                  f"{np.size(self.armature)}")
        if isinstance(self.delay, bool) or self.delay not in (0, 1):
            raise InputValueError(f"plant delay must be 0 or 1 samples, got {self.delay!r}")
        object.__setattr__(self, "drive_lag", checked_lag(self.drive_lag, "plant drive_lag"))

    @property
    def damping(self) -> np.ndarray:
        """The viscous damping b per drive (N s/m | N m s/rad): ``friction.viscous``."""
        return self.friction.viscous

    @classmethod
    def default(cls, mech, *, pi=None, armature=None, damping=None, friction=None,
                force_limit=None, delay: int = 0):
        """URDF model + declared drives (:func:`drive_armature`,
        ``mech.drive_friction``), force limits from the URDF
        (:func:`urdf_force_limit`), no delay. ``damping`` replaces the
        viscous part of the friction (default the declared one), ``friction``
        (a :class:`~prr_dyn.model.friction.DriveFriction`) all of it; not both."""
        from prr_dyn.identification.parameters import _pi0
        n = mech.n
        pi = _pi0(mech.model) if pi is None else np.asarray(pi, float)
        arm = drive_armature(mech) if armature is None else _vec(armature, n, "armature")
        if friction is not None and damping is not None:
            raise InputValueError("give the plant's damping or its friction, not both")
        fr = mech.drive_friction if friction is None else friction
        if damping is not None:
            fr = replace(fr, viscous=_vec(damping, n, "damping"))
        if force_limit is None:
            lim = urdf_force_limit(mech)
        else:
            lim = _vec(force_limit, n, "force_limit", allow_inf=True)
        if np.any(arm < 0) or np.any(fr.viscous < 0) or np.any(lim <= 0):
            raise InputValueError("armature and damping must be >= 0 and force limits > 0")
        return cls(np.asarray(pi, float), arm, fr, lim, delay)


def _vec(x, n, name, allow_inf=False):
    a = np.broadcast_to(np.asarray(x, float), (n,)).copy() if np.ndim(x) == 0 else as_vector(x, n, name)
    if np.any(np.isnan(a)) or (not allow_inf and not np.all(np.isfinite(a))):
        raise InputValueError(f"{name} holds NaN{'' if allow_inf else ' or inf'}: {a}")
    return a
