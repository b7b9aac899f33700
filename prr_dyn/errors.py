"""Typed errors of prr-dyn.

Every error a user can provoke with bad input is a subclass of
:class:`PrrDynError`, so ``except prr_dyn.errors.PrrDynError`` catches them
all, and the command line turns them into one line on stderr (exit status 2)
instead of a traceback. Each class names one cause; the message says which
file, joint, link or value it is about.
"""


class PrrDynError(Exception):
    """Base class of all prr-dyn errors caused by input or configuration."""


class ModelFileError(PrrDynError):
    """A model file is missing, unreadable or malformed (URDF, YAML)."""


class UnsafeXMLError(ModelFileError):
    """An XML file declares a DOCTYPE/entity; entities are never resolved."""


class LoopDefinitionError(ModelFileError):
    """A loop closure names an unknown link/frame or is otherwise ill-formed."""


class ActuationError(PrrDynError):
    """An actuated joint does not exist, is duplicated or is not 1-DoF."""


class UnsupportedJointError(PrrDynError):
    """A joint type the model core does not handle (e.g. nq != nv)."""


class InertiaError(PrrDynError):
    """A body has non-physical inertia (negative mass, not positive
    semidefinite rotational inertia, triangle inequality violated)."""


class MobilityError(PrrDynError):
    """The loop closures do not leave the actuated coordinates as a set of
    independent generalized coordinates: the mechanism is under-determined
    (actuated coordinates do not fix the passive ones) or over-constrained
    (the loops restrict the actuated coordinates)."""


class ClosureError(PrrDynError):
    """The loop closure cannot be satisfied (Newton did not converge) at the
    given actuated coordinates: the loop does not close there."""


class SingularConfiguration(PrrDynError):
    """The configuration is (numerically) singular: the passive coordinates
    or the task pose are not locally determined by the actuated ones."""


class UnreachablePose(PrrDynError):
    """A task-space pose has no inverse-kinematics solution on the assembly
    branch (or violates a joint limit)."""


class InputValueError(PrrDynError, ValueError):
    """An array argument has the wrong shape or holds NaN or inf."""


class ExperimentFileError(InputValueError):
    """An experiment file (YAML) is missing, malformed, or a field has a
    wrong type or value; the message names the file and the field."""
