"""Named plant profiles: what the simulated plant is, by name.

A profile turns a :class:`~prr_dyn.simulation.experiment.Setup` (whose
``plant`` is the URDF model, the drives of its transmissions and the
experiment's payload) into the :class:`~prr_dyn.simulation.simulator.PlantConfig`
a run integrates. ``variation`` (an integer ≥ 0) selects one draw of the
profile's random plant variations (calibration errors, payload uncertainty,
...); the draw depends on the variation number only, never on the order of
runs, so batch and distributed runs see the same plants.

``ideal``
    The setup's plant unchanged: the URDF model, the drives' armature and
    viscous damping, the payload of the experiment. It has no random
    variations (every ``variation`` gives the same plant).
"""
from __future__ import annotations

from prr_dyn.errors import InputValueError

__all__ = ["PROFILES", "plant_profile", "profile_names"]


def _ideal(setup, variation: int):
    return setup.plant


#: name -> function(setup, variation) -> PlantConfig
PROFILES = {"ideal": _ideal}


def profile_names() -> list:
    """The names of the plant profiles."""
    return list(PROFILES)


def plant_profile(setup, name: str = "ideal", variation: int = 0):
    """The :class:`~prr_dyn.simulation.simulator.PlantConfig` of profile
    ``name`` for ``setup``, variation number ``variation`` (int ≥ 0).
    An unknown name is an :class:`~prr_dyn.errors.InputValueError` listing
    the known ones."""
    if name not in PROFILES:
        raise InputValueError(f"unknown plant profile {name!r} (known: {', '.join(PROFILES)})")
    if not (isinstance(variation, int) and not isinstance(variation, bool) and variation >= 0):
        raise InputValueError(f"plant variation must be an integer >= 0, got {variation!r}")
    return PROFILES[name](setup, variation)
