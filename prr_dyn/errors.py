"""Typed errors of prr-dyn.

Every error a user can provoke with bad input is a subclass of
:class:`PrrDynError`, so ``except prr_dyn.errors.PrrDynError`` catches them
all, and the command line turns them into one line on stderr (exit status 2)
instead of a traceback. Each class names one cause; the message says which
file, joint, link or value it is about.
"""
from __future__ import annotations

from collections.abc import Iterable


class PrrDynError(Exception):
    """Base class of all prr-dyn errors caused by input or configuration."""


class ModelFileError(PrrDynError):
    """A model file is missing, unreadable or malformed (URDF, YAML)."""


class UnsafeXMLError(ModelFileError):
    """An XML file declares a DOCTYPE/entity; entities are never resolved."""


class LoopDefinitionError(ModelFileError):
    """A loop closure names an unknown link/frame or is otherwise ill-formed."""


class AssemblyError(LoopDefinitionError):
    """No start configuration closes the loops: the files describe a
    mechanism that cannot be assembled (the message names the worst loop)."""


class OutsideLimitsError(AssemblyError):
    """No start assembles the loops within the joints' URDF position limits;
    without the limits they close with joints outside theirs
    (``load(..., allow_outside_limits=True)`` accepts such an assembly).

    Attributes
    ----------
    joints : tuple of str
        The joints outside their limits.
    values : tuple of float
        Their assembled values (rad or m).
    limits : tuple of (float, float)
        Their (lower, upper) limits (rad or m).
    loops : tuple of str
        The loops whose closure rows depend on these joints.
    """

    def __init__(self, message: str, joints: Iterable[str] = (), values: Iterable[float] = (),
                 limits: Iterable[tuple[float, float]] = (), loops: Iterable[str] = ()) -> None:
        super().__init__(message)
        self.joints, self.values = tuple(joints), tuple(values)
        self.limits, self.loops = tuple(limits), tuple(loops)

    def __reduce__(self) -> tuple[type, tuple]:
        return type(self), (str(self), self.joints, self.values, self.limits, self.loops)


class TreeError(ModelFileError):
    """The URDF links and joints do not form one tree: a link or joint is
    unnamed or its name is used twice, a joint names an unknown parent or
    child link, a link has two parent joints, or there is not exactly one
    root link."""


class JointDefinitionError(ModelFileError):
    """A joint's type, axis, limits or dynamics are missing or have no
    physical meaning (unknown type, zero axis, lower > upper, negative
    velocity/effort limit, damping or friction)."""


class ActuationError(PrrDynError):
    """An actuated joint does not exist, is duplicated or is not 1-DoF."""


class UnsupportedJointError(PrrDynError):
    """A joint type a layer does not handle (e.g. nq != nv in the symbolic
    tree; floating or planar root joints)."""


class InertiaError(PrrDynError):
    """A body has non-physical inertia (negative mass, not positive
    semidefinite rotational inertia, triangle inequality violated) or
    inertia out of floating-point range."""


class MasslessMotionError(InertiaError):
    """The inertia matrix in actuated coordinates H (2.8) is not positive
    definite: some actuated motion moves no mass (e.g. every link massless),
    so the mechanism has no forward dynamics."""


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


class NonFiniteResultError(PrrDynError):
    """A computation on accepted input gave NaN or inf (data out of
    floating-point range); raised instead of returning the value."""


class ExperimentFileError(InputValueError):
    """An experiment file (YAML) is missing, malformed, or a field has a
    wrong type or value; the message names the file and the field."""


class SweepSpecError(InputValueError):
    """A sweep specification (YAML) is missing, malformed, or a field has a
    wrong type or value (unknown key, empty list, unknown controller or
    plant profile); the message names the file and the field."""


class SchedulerUnreachable(PrrDynError):
    """The Dask scheduler of a sweep cannot be reached within the connect
    timeout (the message names the address and the timeout)."""


class ControllerScopeError(PrrDynError):
    """A controller's design does not cover this mechanism or experiment:
    an assumption of its mathematics fails (e.g. the convex synchronized
    design of thesis ch. 6 needs as many drives as task coordinates, a task
    Jacobian of full rank and a path that translates the task frame); the
    message names the assumption and the numbers that break it."""
