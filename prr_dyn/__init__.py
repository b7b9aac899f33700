"""prr-dyn: dynamics and control of closed-chain (parallel) manipulators.

Describe a mechanism once, as URDF with loop closures; query its dynamics in
actuated coordinates (Ren 2006, ch. 2: natural orthogonal complement)::

    import prr_dyn
    mech = prr_dyn.load()                            # the built-in P-R-R
    s = mech.state([0.01, 0.0, -0.01], [0.1, 0.0, 0.0])   # m, m/s
    s.H, s.C, s.G                                    # (2.8), (2.9), gravity
    prr_dyn.forward_dynamics(s, [1.0, 0.0, 0.0])     # m/s² from N

Layers (sub-packages, from the bottom up; docs/architecture.md, "Layout",
enforced by the import-linter contract of pyproject.toml): ``model``
(description, mechanism, closure, state, kinematics, properties),
``symbolic`` (CasADi model and export), ``reference`` (trajectories),
``identification`` (parameters, regressor), ``prr_dyn.control``
(controllers), ``simulation`` (simulator, metrics, runner), ``sweep``,
``thesis`` (the P-R-R's analytic IK, the thesis's presets, ``prr-dyn
reproduce``) and ``interop`` (MJCF), ``cli``.
"""
from typing import TYPE_CHECKING, Any

from prr_dyn.errors import PrrDynError

if TYPE_CHECKING:
    from prr_dyn.model.mechanism import BUILTIN, Mechanism, load
    from prr_dyn.model.state import State, bias_force, forward_dynamics, inverse_dynamics

__all__ = ["load", "Mechanism", "State", "forward_dynamics", "inverse_dynamics",
           "bias_force", "BUILTIN", "PrrDynError"]
__version__ = "0.1.0"

#: The public names, imported on first access (PEP 562), so that importing
#: ``prr_dyn`` (e.g. for the command line or the errors) costs nothing until
#: a model is loaded; Pinocchio is then imported with the model layer.
_LAZY = {"load": "prr_dyn.model.mechanism", "Mechanism": "prr_dyn.model.mechanism",
         "BUILTIN": "prr_dyn.model.mechanism", "State": "prr_dyn.model.state",
         "forward_dynamics": "prr_dyn.model.state", "inverse_dynamics": "prr_dyn.model.state",
         "bias_force": "prr_dyn.model.state"}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'prr_dyn' has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
