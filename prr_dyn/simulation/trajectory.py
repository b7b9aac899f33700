"""Former name of :mod:`prr_dyn.reference.trajectory` (the reference layer,
below the controllers): the same module object, so that
``prr_dyn.simulation.trajectory.Reference`` and its other names keep working."""
import sys

from prr_dyn.reference import trajectory as _trajectory

sys.modules[__name__] = _trajectory
