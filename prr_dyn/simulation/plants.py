"""Named plant profiles: what the simulated plant is, by name.

A profile turns a :class:`~prr_dyn.simulation.experiment.Setup` (whose
``plant`` is the URDF model, the drives of its transmissions and the
experiment's payload) into the :class:`~prr_dyn.simulation.simulator.PlantConfig`
a run integrates. ``variation`` (an integer ≥ 0) selects one draw of the
profile's random plant variations (calibration errors, payload uncertainty,
...); the draw comes from ``numpy.random.default_rng`` seeded with a hash
of (profile, variation) (:func:`variation_rng`), so it depends on the
variation number only, never on the order of runs: batch and distributed
runs see the same plants. Every variation is an input of the compiled
step and loop (π, friction, delay, geometry): N variations cost no compile.

``ideal``
    The setup's plant unchanged: the URDF model, the drives' armature and
    declared friction (for the built-in P-R-R: viscous damping only), the
    payload of the experiment, no delay. It has no random variations
    (every ``variation`` gives the same plant).

``lab``
    The laboratory's plant as far as the thesis lets us know it (values and
    reasons: docs/plant.md): drive friction (viscous, Coulomb, Stribeck;
    :func:`lab_friction`), an uncertain carried mass (:func:`payload_draw`),
    geometric calibration errors within the mechanism's tolerances
    (:func:`geometry_draw`), a computation delay :data:`LAB_DELAY`, the drives'
    current-loop lag :data:`LAB_DRIVE_LAG`, the encoders as in every run
    (:func:`lab_plant`). Four of its magnitudes (the drive lag, the
    Coulomb and viscous friction levels, the size of the calibration
    errors: :data:`LAB_PARAMETERS`) and the delay
    (:data:`LAB_DELAY_CHOICES`) are identified by
    ``scripts/identify_lab.py`` on the thesis's ch. 4 tables (4.2, 4.3) and
    stored in ``lab_fit.json`` beside this module (:data:`LAB_FIT`); the controllers run on
    it with the gains tuned on it where the experiment has some (the P-R-R
    presets' ``plant_controllers``, :data:`prr_dyn.thesis.experiments.LAB_TUNED`;
    :func:`tuned_options`), else with the experiment's gains or the gain
    rule, and the run's report says so.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from prr_dyn.control.registry import GAIN_OPTIONS as _GAIN_OPTIONS
from prr_dyn.errors import InputValueError
from prr_dyn.model.friction import DriveFriction

__all__ = ["PROFILES", "plant_profile", "profile_names", "variation_rng", "lab_friction",
           "payload_draw", "SliderFriction", "PRR_SLIDER", "LAB_DRIVES", "LAB_FRICTION_SCALE",
           "LAB_COULOMB_FRACTION", "LAB_STATIC_RATIO", "STICK_RATE_BOUND", "PAYLOAD_TOLERANCE",
           "LAB_DELAY", "LAB_DELAY_CHOICES", "LAB_DRIVE_LAG", "LAB_DRIVE_LAG_BOUNDS", "stick_rate",
           "LAB_FRICTION_SCALE_BOUNDS",
           "LAB_GEOMETRY", "geometry_draw", "LAB_PARAMETERS", "LAB_FIT", "LAB_VISCOUS_SCALE",
           "LAB_VISCOUS_SCALE_BOUNDS", "LAB_GEOMETRY_SCALE", "LAB_GEOMETRY_SCALE_BOUNDS", "load_fit",
           "lab_plant", "tuned_options", "GAIN_OPTIONS"]


def _ideal(setup, variation: int):
    return setup.plant


# --------------------------------------------------------------------------
# the lab profile
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class SliderFriction:
    """Friction a laboratory drive adds to the declared one, per joint at
    scale 1: viscous ``viscous`` (N s/m | N m s/rad), Coulomb ``coulomb``
    and break-away ``static`` (N | N m), Stribeck velocity
    ``stribeck_velocity`` and smoothing ``smoothing`` (m/s | rad/s)."""
    viscous: float
    coulomb: float
    static: float
    stribeck_velocity: float
    smoothing: float


#: The P-R-R's sliders (Aerotech BM200 motor, THK KR3306 ball-screw
#: actuator, 6 mm lead: N = 2π/0.006 = 1047 rad/m; thesis §4.2). Provisional
#: magnitudes, each with its reason:
#:
#: * Coulomb 40 N: a few % of the drive's continuous force (a motor of the
#:   BM200's class gives about 1 N m continuously, ≈ 1 kN through the
#:   lead), the order of a preloaded ball screw's starting torque (a few
#:   10⁻² N m, i.e. 20-50 N through the lead) plus the guide's seals and
#:   the motor's bearings;
#: * break-away 52 N = 1.3 × Coulomb: the Stribeck peak of lubricated steel
#:   contacts is typically 20-50 % above the sliding friction;
#: * Stribeck velocity 0.01 m/s: lubricated rolling contacts leave the
#:   boundary regime at mm/s to cm/s;
#: * viscous 50 N s/m on top of the declared 8.29 N s/m of the motor: the
#:   grease of screw and guide, ~10 N at the presets' 0.2 m/s;
#: * smoothing ε = 4 mm/s: far below the presets' 0.2-0.26 m/s, and
#:   h F_s/(ε m) = 1 ms × 52 N / (4 mm/s × 14.26 kg) ≈ 0.9 with the
#:   armature alone as m, 0.57 with the slider's apparent mass
#:   (:func:`stick_rate`): RK4 at one substep stays accurate and far from
#:   its stability limit 2.8.
PRR_SLIDER = SliderFriction(viscous=50.0, coulomb=40.0, static=52.0, stribeck_velocity=0.01,
                            smoothing=0.004)

#: Lab drive friction of named mechanisms (``mech.name``), every actuated joint alike.
LAB_DRIVES = {"prr": PRR_SLIDER}

#: Physical range of :data:`LAB_FRICTION_SCALE`: Coulomb 20-100 N at the
#: slider, i.e. 0.02-0.1 N m at the motor through the 6 mm lead (a
#: preloaded miniature ball screw's starting torque alone is ~0.01-0.05 N m;
#: 0.1 N m, a tenth of the motor's continuous torque, would be a badly
#: adjusted or dry stage).
LAB_FRICTION_SCALE_BOUNDS = (0.5, 2.5)

#: Any other mechanism: Coulomb friction this fraction of its finite
#: ``<limit effort>`` (1 %: the P-R-R's 40 N of its 4000 N limit), break-away
#: :data:`LAB_STATIC_RATIO` times it, the declared v_s, and the declared ε
#: raised where needed so that h F_s (H + J)⁻¹_ii / ε ≤ :data:`STICK_RATE_BOUND`
#: at the reference configuration (RK4 accurate at one substep).
LAB_COULOMB_FRACTION = 0.01
LAB_STATIC_RATIO = 1.3
STICK_RATE_BOUND = 0.5

#: The carried mass (the task frame's body, with the experiment's payload
#: if it is in the plant) is known within ±2 %, drawn uniformly per
#: variation: for the P-R-R ±81 g of the 4.045 kg platform (±98 g with the
#: 0.846 kg payload). The thesis gives the masses without a tolerance;
#: ±2 % stands for the screws, cable and fixture of what is attached to
#: the platform.
PAYLOAD_TOLERANCE = 0.02

#: Samples of computation delay the lab plant may have: the thesis's DSP
#: board samples at 1 ms (§4.2) without saying when the command is
#: written: 0 if the force computed from y_k is written at once, 1 if at
#: the next sampling instant (the usual interrupt-driven loop). Which one
#: is identified with the other parameters (:data:`LAB_FIT`).
LAB_DELAY_CHOICES = (0, 1)

#: Physical range of the drives' current-loop time constant T_a (s;
#: :mod:`prr_dyn.model.drive_lag`): the BM200's servo amplifier of the
#: time (a PWM drive switching at 10-20 kHz) closes its current loop at
#: about 0.1-1.6 kHz, i.e. T_a = 1/(2π f) of 0.1 ms (1.6 kHz, a fast
#: digital current loop) to 1.5 ms (106 Hz, a slow analog loop detuned for
#: a high-inductance motor winding).
LAB_DRIVE_LAG_BOUNDS = (1e-4, 1.5e-3)

#: Physical range of :data:`LAB_VISCOUS_SCALE`: 10-200 N s/m added to the
#: declared viscous damping, i.e. 2-40 N at the presets' 0.2 m/s (a
#: lightly greased screw and guide up to a cold, stiff grease).
LAB_VISCOUS_SCALE_BOUNDS = (0.2, 4.0)

#: Physical range of :data:`LAB_GEOMETRY_SCALE`, the factor on the
#: mechanism's geometric tolerances (P-R-R: 0.05-0.1 mm, 0.05°,
#: :data:`prr_dyn.thesis.prr.CALIBRATION_TOLERANCES`) within which the
#: calibration errors are drawn: 0 (a perfectly calibrated machine) to 3
#: (0.15-0.3 mm and 0.15°: a fixture measured with a caliper, not a
#: coordinate measuring machine).
LAB_GEOMETRY_SCALE_BOUNDS = (0.0, 3.0)

#: The identified parameters of the lab plant, in the fit's order:
#: name → (physical range, unit, what it is). Ranges: the constants'
#: ``*_BOUNDS`` (each with its reason).
LAB_PARAMETERS = {
    "drive_lag": (LAB_DRIVE_LAG_BOUNDS, "s", "the drives' current-loop time constant T_a"),
    "friction_scale": (LAB_FRICTION_SCALE_BOUNDS, "1",
                       "factor on the Coulomb and break-away friction (and ε) of PRR_SLIDER"),
    "viscous_scale": (LAB_VISCOUS_SCALE_BOUNDS, "1", "factor on the viscous friction added by PRR_SLIDER"),
    "geometry_scale": (LAB_GEOMETRY_SCALE_BOUNDS, "1",
                       "factor on the geometric tolerances of the calibration errors' draw"),
}

#: The stored identification (``lab_fit.json`` beside this module, written
#: by ``python scripts/identify_lab.py --write``): ``parameters`` (name →
#: ``value``, ``ci95``, ``unit``), the ``gains`` it was fitted at, the
#: ``command`` that produced it.
_FIT_FILE = Path(__file__).with_name("lab_fit.json")


def load_fit(path=None) -> dict:
    """The stored identification of the lab plant (:data:`LAB_FIT`) from
    ``path`` (default ``lab_fit.json`` beside this module); a value outside
    its range of :data:`LAB_PARAMETERS`, a delay not in
    :data:`LAB_DELAY_CHOICES`, or a parameter missing, is an
    :class:`~prr_dyn.errors.InputValueError`."""
    fit = json.loads(Path(path or _FIT_FILE).read_text())
    for name, ((lo, hi), _, _) in LAB_PARAMETERS.items():
        v = fit.get("parameters", {}).get(name, {}).get("value")
        if not (isinstance(v, (int, float)) and lo <= v <= hi):
            raise InputValueError(f"lab fit {path or _FIT_FILE}: {name} = {v!r} is not in [{lo}, {hi}]")
    d = fit.get("delay", {}).get("value")
    if isinstance(d, bool) or d not in LAB_DELAY_CHOICES:
        raise InputValueError(f"lab fit {path or _FIT_FILE}: delay = {d!r} is not one of {LAB_DELAY_CHOICES}")
    return fit


LAB_FIT = load_fit()

#: The factor on :data:`PRR_SLIDER`'s Coulomb and break-away friction (and
#: on ε with them, so that the smoothed stick's stiffness F_s/ε and with it
#: h F_s/(ε m) do not change): identified (:data:`LAB_FIT`).
LAB_FRICTION_SCALE = float(LAB_FIT["parameters"]["friction_scale"]["value"])

#: The factor on :data:`PRR_SLIDER`'s added viscous friction: identified (:data:`LAB_FIT`).
LAB_VISCOUS_SCALE = float(LAB_FIT["parameters"]["viscous_scale"]["value"])

#: The factor on the geometric tolerances of the calibration errors' draw:
#: identified (:data:`LAB_FIT`).
LAB_GEOMETRY_SCALE = float(LAB_FIT["parameters"]["geometry_scale"]["value"])

#: Samples of computation delay of the lab plant, one of
#: :data:`LAB_DELAY_CHOICES`: identified (:data:`LAB_FIT`).
LAB_DELAY = int(LAB_FIT["delay"]["value"])

#: The drives' current-loop time constant T_a (s) of the lab plant:
#: identified (:data:`LAB_FIT`).
LAB_DRIVE_LAG = float(LAB_FIT["parameters"]["drive_lag"]["value"])


def variation_rng(profile: str, variation: int) -> np.random.Generator:
    """``numpy.random.default_rng`` seeded by sha256 of "profile:variation":
    the draws of a plant variation, independent of anything else."""
    digest = hashlib.sha256(f"{profile}:{int(variation)}".encode()).digest()
    return np.random.default_rng(int.from_bytes(digest[:8], "little"))


def stick_rate(mech, friction: DriveFriction, dt: float) -> np.ndarray:
    """h F_s,i (H + J)⁻¹_ii / ε_i per drive at the reference configuration
    (``mech.neutral``): the step's rate of the smoothed Coulomb term near
    zero velocity, with the other joints free (1/(H + J)⁻¹_ii is the
    joint's apparent mass). Below 1 keeps one RK4 substep accurate."""
    H = mech.state(mech.neutral[mech.idx_qa], q_guess=mech.neutral).H + np.diag(mech.drive_armature)
    return dt * np.maximum(friction.static, friction.coulomb) * np.diag(np.linalg.inv(H)) \
        / friction.smoothing


def lab_friction(mech, scale: float | None = None, dt: float = 1e-3,
                 viscous_scale: float | None = None) -> DriveFriction:
    """The lab's drive friction of ``mech``: its declared friction
    (``mech.drive_friction``) plus the mechanism's entry of
    :data:`LAB_DRIVES`, its Coulomb, break-away and ε times ``scale``
    (None: the identified :data:`LAB_FRICTION_SCALE`) and its viscous term
    times ``viscous_scale`` (None: the identified :data:`LAB_VISCOUS_SCALE`),
    or else the generic rule (:data:`LAB_COULOMB_FRACTION` of the effort
    limit times ``scale``, None: 1, as no table identifies it;
    :data:`LAB_STATIC_RATIO`, ε raised to keep :func:`stick_rate` at ``dt``
    (s) ≤ :data:`STICK_RATE_BOUND`)."""
    entry = LAB_DRIVES.get(mech.name)
    if scale is None:
        scale = LAB_FRICTION_SCALE if entry is not None else 1.0
    if viscous_scale is None:
        viscous_scale = LAB_VISCOUS_SCALE
    for name, v in (("scale", scale), ("viscous scale", viscous_scale)):
        if not (np.isfinite(v) and v >= 0):
            raise InputValueError(f"lab friction {name} must be >= 0, got {v!r}")
    fr, n = mech.drive_friction, mech.n
    if entry is not None:
        return DriveFriction.make(
            n, fr.viscous + viscous_scale * entry.viscous, fr.coulomb + scale * entry.coulomb,
            fr.static + scale * entry.static, np.full(n, entry.stribeck_velocity),
            np.full(n, (scale if scale > 0 else 1.0) * entry.smoothing), joints=mech.actuated_joints)
    lim = np.asarray(mech.model.effortLimit, float)[mech.idx_a]
    coulomb = scale * LAB_COULOMB_FRACTION * np.where(np.isfinite(lim) & (lim > 0), lim, 0.0)
    out = DriveFriction.make(n, fr.viscous, fr.coulomb + coulomb,
                             fr.static + LAB_STATIC_RATIO * coulomb, fr.stribeck_velocity,
                             fr.smoothing, joints=mech.actuated_joints)
    rate = stick_rate(mech, out, dt)
    return replace(out, smoothing=out.smoothing * np.maximum(1.0, rate / STICK_RATE_BOUND))


def _carrier(setup):
    """(link, point in the link's frame (m), joint index) where the carried
    mass sits: the experiment's payload if it is in the plant, else the
    task frame."""
    mech, exp = setup.mech, setup.experiment
    model = mech.model
    if exp is not None and exp.payload is not None and (setup.payload or not exp.payload_variant):
        link, point = exp.payload.link, np.asarray(exp.payload.point, float)
        frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
        return link, point, frame.parentJoint
    frame = model.frames[mech.task_frame]
    if frame.type == pin.FrameType.BODY:
        return frame.name, np.zeros(3), frame.parentJoint
    body = next(f for f in model.frames
                if f.type == pin.FrameType.BODY and f.parentJoint == frame.parentJoint)
    return body.name, (body.placement.inverse() * frame.placement).translation, frame.parentJoint


def payload_draw(setup, rng, tolerance: float = PAYLOAD_TOLERANCE) -> np.ndarray:
    """π of ``setup.plant`` with the carried mass m (its body's mass in the
    plant's π, payload included) changed by δm ~ U(−tolerance, +tolerance)·m,
    a point mass at the carrier (:func:`_carrier`) through
    :func:`~prr_dyn.identification.parameters.payload_set`."""
    from prr_dyn.identification.parameters import payload_set
    link, point, j = _carrier(setup)
    carried = float(setup.plant.pi[10 * (j - 1)])
    ps = payload_set(setup.mech, link, point, mass=1.0)
    return setup.plant.pi + ps.pi(np.array([tolerance * carried * rng.uniform(-1.0, 1.0)]))


#: Geometric calibration errors of named mechanisms (``mech.name``):
#: "module:function" of ``f(mech, rng) -> γ`` (a
#: :class:`~prr_dyn.simulation.simulator.PlantConfig` ``geometry``, drawn
#: within the mechanism's stated tolerances). A mechanism without an entry
#: keeps its nominal geometry on the lab plant: tolerances are a property
#: of the machine, not a default.
LAB_GEOMETRY = {"prr": "prr_dyn.thesis.prr:calibration_errors"}


def geometry_draw(mech, rng, scale: float = 1.0):
    """γ of ``mech`` from its :data:`LAB_GEOMETRY` entry times ``scale``
    (the draw is uniform within the tolerances, so this is the draw within
    ``scale`` × the tolerances from the same generator), or None (nominal)."""
    import importlib
    if not (np.isfinite(scale) and scale >= 0):
        raise InputValueError(f"lab geometry scale must be >= 0, got {scale!r}")
    entry = LAB_GEOMETRY.get(mech.name)
    if entry is None:
        return None
    module, _, attr = entry.partition(":")
    return scale * getattr(importlib.import_module(module), attr)(mech, rng)


def lab_plant(setup, variation: int = 0, friction_scale: float | None = None,
              drive_lag: float = LAB_DRIVE_LAG, viscous_scale: float | None = None,
              geometry_scale: float = LAB_GEOMETRY_SCALE, delay: int = LAB_DELAY):
    """The ``lab`` plant of ``setup``, variation ``variation``, with the
    added friction at ``friction_scale`` and ``viscous_scale``
    (:func:`lab_friction`; None: its defaults): one draw of the carried mass
    (:func:`payload_draw`) and then of the geometric calibration errors
    within ``geometry_scale`` × the tolerances (:func:`geometry_draw`) from
    :func:`variation_rng`, ``delay`` samples of computation delay, the
    drives' current-loop lag ``drive_lag`` (s). The defaults are the
    identified values (:data:`LAB_FIT`)."""
    rng = variation_rng("lab", variation)
    pi = payload_draw(setup, rng)
    return replace(setup.plant, pi=pi,
                   friction=lab_friction(setup.mech, friction_scale, setup.dt, viscous_scale),
                   delay=delay, geometry=geometry_draw(setup.mech, rng, geometry_scale),
                   drive_lag=drive_lag)


def _lab(setup, variation: int):
    return lab_plant(setup, variation)


#: name -> function(setup, variation) -> PlantConfig
PROFILES = {"ideal": _ideal, "lab": _lab}

#: Options that set a controller's gains (:data:`prr_dyn.control.registry.GAIN_OPTIONS`).
GAIN_OPTIONS = _GAIN_OPTIONS


def tuned_options(profile: str, controller: str, options=None, experiment=None) -> dict:
    """``options`` (a dict, default empty) over the gains of ``controller``
    tuned on plant ``profile`` for ``experiment`` (its ``plant_controllers``,
    e.g. the P-R-R presets' :data:`~prr_dyn.thesis.experiments.LAB_TUNED`),
    added when ``options`` sets none of :data:`GAIN_OPTIONS`; without an
    experiment, or one with no such tuning, ``options`` alone. An unknown
    profile is an :class:`~prr_dyn.errors.InputValueError`."""
    if profile not in PROFILES:
        raise InputValueError(f"unknown plant profile {profile!r} (known: {', '.join(PROFILES)})")
    options = dict(options or {})
    if any(k in options for k in GAIN_OPTIONS) or experiment is None:
        return options
    tuned = getattr(experiment, "plant_controllers", {}).get(profile, {}).get(controller, {})
    return {**tuned, **options}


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
    if not (isinstance(variation, (int, np.integer)) and not isinstance(variation, bool)
            and variation >= 0):
        raise InputValueError(f"plant variation must be an integer >= 0, got {variation!r}")
    return PROFILES[name](setup, int(variation))
