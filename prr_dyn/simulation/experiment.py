"""An experiment on any mechanism: path, limits, payload, estimated parameters.

An :class:`Experiment` says *what* is run: the model (a built-in name or a
URDF path, optional Extended-URDF YAML side file), the task-space vertices
(k × m, SI: m and rad in the mechanism's task coordinates, see
:mod:`prr_dyn.model.kinematics`), the limits v_max (m/s), a_max (m/s²) of
the translational path parameter (ω_max, α_max for a pure rotation), the
dwell after each arrival (s), an optional duration (s), an optional
:class:`Payload` in the plant and the parameter groups θ the adaptive
controllers estimate. :func:`setup` turns it into a :class:`Setup` (the
mechanism, the joint-space reference, the plant) that the runner simulates.

Experiments come from presets (the thesis's, :mod:`prr_dyn.thesis.experiments`)
or from experiment files (:mod:`prr_dyn.simulation.experiment_file`);
:func:`resolve` finds either by name or path. Preset modules are named in
:data:`PRESET_MODULES` and imported on first use, so that this package does
not depend on the thesis package.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from prr_dyn.errors import ExperimentFileError, InputValueError
from prr_dyn.reference import trajectory
from prr_dyn.reference.trajectory import check_joint_limits

if TYPE_CHECKING:
    from prr_dyn.model.mechanism import Mechanism
    from prr_dyn.reference.trajectory import Reference
    from prr_dyn.simulation.config import PlantConfig

__all__ = ["Experiment", "Payload", "Setup", "setup", "resolve", "preset_names", "check_joint_limits",
           "PRESET_MODULES", "DEFAULT_OMEGA_MAX", "DEFAULT_ALPHA_MAX"]

#: Modules with a ``PRESETS`` dict {name: Experiment}; searched in order.
PRESET_MODULES = ["prr_dyn.thesis.experiments"]

#: Limits of a pure rotation (rad/s, rad/s²) when the experiment gives none.
DEFAULT_OMEGA_MAX = 1.0
DEFAULT_ALPHA_MAX = 100.0


@dataclass(frozen=True)
class Payload:
    """A point mass ``mass`` (kg) at ``point`` (m) in the frame of ``link``,
    optionally with rotational inertia ``inertia`` (3 × 3, kg m², about its
    centre). It is in the plant, never in the controllers' model."""
    link: str
    point: tuple
    mass: float
    inertia: object = None

    def pi(self, mech) -> np.ndarray:
        """π of the mechanism with this payload added (the URDF's π + the payload's)."""
        from prr_dyn.identification.parameters import _pi0, payload_set
        ps = payload_set(mech, self.link, self.point, mass=self.mass, inertia=self.inertia)
        return _pi0(mech.model) + ps.pi(ps.nominal)


@dataclass(frozen=True)
class Experiment:
    """An experiment (module docstring). Vertices (k × m, m and rad), limits,
    dwell (s) after each arrival, duration (s, None = end of the last dwell).

    ``payload_variant``: the experiment is run with and without ``payload``
    (the payload only with ``payload=True``); otherwise a given ``payload``
    is always in the plant. ``parameters``: the estimated θ, either
    ``{name: (link, ...)}`` (masses with known geometry,
    :func:`~prr_dyn.identification.parameters.mass_set`), ``"full"`` (10 per
    body) or None (the controllers' default); ``theta0``: θ̂(0) per name (kg;
    default the model's values). ``tables``: reference numbers to print
    beside the simulated ones, {payload: (label, {column: {metric: value}})}.
    ``ik``: a factory ``ik(mech) -> (pose -> q_a)`` (None: the generic
    Newton IK, :func:`prr_dyn.model.inverse_kinematics.solve`).
    ``coordinates``: the names of the vertices' columns, checked against
    the mechanism's task coordinates (None: not checked); ``source``: the
    file it was read from ("preset" for a preset); ``controllers``: default
    options per controller for this experiment, {name: {option: value}}
    (e.g. the bandwidth ``prr-dyn tune`` chose for this mechanism), whose
    gains are reported with the source ``gains_source`` ("experiment" for a
    file, "tuned" for the thesis's presets); ``plant_controllers``: the
    options tuned on a plant profile, {profile: {controller: {option:
    value}}}, used in place of ``controllers``' gains on that profile
    (:func:`prr_dyn.control.registry.layered_options`).
    """
    name: str
    title: str
    section: str
    vertices: np.ndarray
    v_max: float
    a_max: float
    dwell: float = 0.0
    duration: float | None = None
    payload_variant: bool = False
    notes: str = ""
    model: str = "prr"
    yaml: str | None = None
    allow_outside_limits: bool = False
    payload: Payload | None = None
    parameters: object = None
    theta0: dict | None = None
    omega_max: float = DEFAULT_OMEGA_MAX
    alpha_max: float = DEFAULT_ALPHA_MAX
    tables: dict = field(default_factory=dict)
    ik: object = None
    source: str = ""
    coordinates: tuple | None = None
    controllers: dict = field(default_factory=dict)
    gains_source: str = "experiment"
    plant_controllers: dict = field(default_factory=dict)

    def thesis_table(self, payload: bool):
        """(label, {column: {metric: value}}) printed beside the run, or None."""
        return self.tables.get(bool(payload))

    def controller_options(self, controller: str, options=None) -> dict:
        """The experiment's options for ``controller`` updated with ``options``."""
        return dict(self.controllers.get(controller, {}), **(options or {}))

    def parameter_set(self, mech):
        """The :class:`~prr_dyn.identification.parameters.ParameterSet` of
        ``parameters`` on ``mech``, or None for the controllers' default."""
        from prr_dyn.identification.parameters import full_set, mass_set
        if self.parameters is None:
            return None
        if isinstance(self.parameters, str):
            if self.parameters == "full":
                return full_set(mech)
            raise InputValueError(f"experiment {self.name!r}: parameters must be 'full' or groups, "
                                  f"got {self.parameters!r}")
        return mass_set(mech, dict(self.parameters))

    def initial_estimate(self, pset):
        """θ̂(0) of ``pset`` from ``theta0`` (nominal where not given), or None."""
        if not self.theta0 or pset is None:
            return None
        theta = pset.nominal.copy()
        for k, v in self.theta0.items():
            if k not in pset.names:
                raise InputValueError(f"experiment {self.name!r}: theta0 names {k!r}, not one of "
                                      f"the parameters {list(pset.names)}")
            theta[pset.names.index(k)] = v
        return theta


@dataclass
class Setup:
    """Everything a run needs: mechanism, experiment, reference, plant.
    ``payload``: whether the experiment's payload is in the plant (asked for
    with ``payload=True`` for a preset's payload variant, always for an
    experiment file's payload)."""
    mech: Mechanism
    experiment: Experiment
    payload: bool
    reference: Reference
    plant: PlantConfig
    dt: float
    extra: dict = field(default_factory=dict)


def _presets() -> dict:
    out = {}
    for module in PRESET_MODULES:
        for k, v in importlib.import_module(module).PRESETS.items():
            out.setdefault(k, v)
    return out


def preset_names() -> list:
    """Names of every preset (of :data:`PRESET_MODULES`) and of the
    experiment files shipped with prr-dyn."""
    from prr_dyn.simulation.experiment_file import shipped
    return list(_presets()) + [k for k in shipped() if k not in _presets()]


def resolve(experiment) -> Experiment:
    """An :class:`Experiment` from itself, a preset name, the name of a
    shipped experiment file or the path of an experiment file (YAML)."""
    from prr_dyn.simulation import experiment_file
    if isinstance(experiment, Experiment):
        return experiment
    if not isinstance(experiment, (str, Path)):
        raise InputValueError(f"an experiment is a preset name or a file path, got {experiment!r}")
    presets = _presets()
    if str(experiment) in presets and not Path(experiment).is_file():
        return presets[str(experiment)]
    path = Path(experiment)
    if path.is_file():
        return experiment_file.load(path)
    shipped = experiment_file.shipped()
    if str(experiment) in shipped:
        return experiment_file.load(shipped[str(experiment)])
    if path.suffix in (".yaml", ".yml"):
        raise InputValueError(f"experiment file {str(experiment)!r} does not exist")
    raise InputValueError(f"unknown experiment {str(experiment)!r} (presets: "
                          f"{', '.join(preset_names())}; or the path of an experiment file)")


def setup(experiment, *, payload: bool = False, mech=None, dt: float = 1e-3,
          profile: str = "trapezoid", j_max: float | None = None, plant=None) -> Setup:
    """Build the reference and the plant of ``experiment`` (an
    :class:`Experiment`, a preset name or a file, :func:`resolve`).

    The mechanism is ``mech`` or loaded from the experiment's model; the
    task path is mapped to joint space by the experiment's IK (default the
    generic Newton IK); ``payload=True`` adds the payload of an experiment
    with a payload variant (:class:`InputValueError` otherwise)."""
    from prr_dyn.model import mechanism
    from prr_dyn.simulation.simulator import PlantConfig
    exp = resolve(experiment)
    if payload and not exp.payload_variant:
        with_payload = [k for k, e in _presets().items() if e.payload_variant]
        raise InputValueError(f"experiment {exp.name!r} has no payload variant "
                              f"(--payload is for {', '.join(with_payload)}; an experiment file's "
                              "payload is always in the plant)")
    mech = mech or mechanism.load(exp.model, exp.yaml, allow_outside_limits=exp.allow_outside_limits)
    n_task = len(mech.task_coordinates)
    if exp.coordinates is not None and tuple(exp.coordinates) != tuple(mech.task_coordinates):
        raise ExperimentFileError(_coordinates_message(exp, mech))
    try:
        exp.initial_estimate(exp.parameter_set(mech))
    except InputValueError as exc:
        raise ExperimentFileError(f"experiment {exp.name!r} ({exp.source}): field 'parameters': "
                                  f"{exc}") from None
    if exp.vertices.shape[1] != n_task:
        raise InputValueError(f"experiment {exp.name!r}: vertices have {exp.vertices.shape[1]} "
                              f"coordinates, the task of {mech.name} has {n_task} "
                              f"({' '.join(mech.task_coordinates)})")
    task = trajectory.task_trajectory(exp.vertices, v_max=exp.v_max, a_max=exp.a_max,
                                      dwell=exp.dwell, duration=exp.duration, dt=dt,
                                      profile=profile, j_max=j_max,
                                      angle_rows=trajectory.angle_rows(mech),
                                      omega_max=exp.omega_max, alpha_max=exp.alpha_max)
    ik = exp.ik(mech) if exp.ik is not None else None
    ref = trajectory.to_joint_space(task, mech, ik)
    check_joint_limits(mech, ref, exp.name)
    with_payload = exp.payload is not None and (payload or not exp.payload_variant)
    if plant is None:
        plant = PlantConfig.default(mech, pi=exp.payload.pi(mech) if with_payload else None)
    return Setup(mech, exp, with_payload, ref, plant, dt)


def _coordinates_message(exp, mech) -> str:
    """Why the experiment's ``coordinates`` are not ``mech``'s task
    coordinates, and what to change: without a ``<task>`` element the
    element to add, naming the frame the task uses now as the candidate."""
    asked, has = " ".join(exp.coordinates), " ".join(mech.task_coordinates)
    head = (f"experiment {exp.name!r} ({exp.source}): field 'coordinates': {asked} are not the "
            f"task coordinates of {mech.name}")
    if mech.description.task_coordinates is None:
        frame = mech.model.frames[mech.task_frame].name
        return (f"{head} ({has}, the default: the model has no <task> element); add "
                f'<task frame="{frame}" coordinates="{asked}"/> to the URDF, with the frame '
                f"whose pose the coordinates describe ({frame!r} is the one used now)")
    return (f"{head} (its <task> names {has}); list those in the experiment file, or change "
            "the URDF's <task coordinates>")
