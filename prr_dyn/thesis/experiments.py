"""The thesis's experiments as named presets, on the built-in P-R-R.

Everything specific to the P-R-R experiments lives here: the paths, the
limits, the payload, the thesis's tables. Numbers from the thesis (ch. 4-6;
docs/departures.md, "Numbers taken from the thesis"); poses (x, y, φ) in the thesis's
task frame, converted to SI here:

=============  ==============================================  =========  ===========  ========  ==============
preset         path (mm, mm, deg)                              v_max m/s  a_max m/s²   dwell s   duration s
=============  ==============================================  =========  ===========  ========  ==============
ch4-line       (5, 0, 45) → (40, 10, 45.04)                    0.16       80           –         1.5 (printed)
ch4-quad       (5,0) → (40,10) → (60,70) → (30,50) → (5,0),    0.16       80           0.5       motion + dwells
               φ = 44.3
ch5-line       (0, 0, 44.33) → (5, 3, 45.03)                   0.261      124          –         0.2 (printed)
ch5-quad       as ch4-quad                                     0.2        100          0.2       motion + dwells
ch6-step       (0, 0, 45) → (0, 30, 45)                        0.16       80           –         0.5 (chosen)
prr-tuning     (15,10,45) → (55,25,45.5) → (25,60,44.5) →      0.2        100          0.3       motion + dwells
               (15, 10, 45): the tuning path (not the thesis's)
=============  ==============================================  =========  ===========  ========  ==============

Each moves under its limits (the printed durations are longer than the
motions: the ch. 4 line moves in 0.23 s) and then dwells at the end until
the duration. The dwell "at each vertex" of the quadrangles follows every
arrival, the last one included. ch6-step's duration is not printed; 0.5 s
holds the 0.19 s step and its settling (the specification ϕ_ST ≤ 0.14 s).

Payload (ch. 5 only, Tables 5.5, 5.6): the platform with payload weighs
4.891 kg against 4.045 kg, so 0.846 kg "fixed on the platform at its
geometry center", modelled as a point mass at the platform centre
(``platform_center``; its own rotational inertia is not given). It is in
the plant, never in the controllers' model.

Gains (``controllers``, source ``tuned``): every preset runs each
controller at the bandwidth the one tuning protocol chose for the P-R-R
(``prr-dyn tune prr-tuning``, :mod:`prr_dyn.simulation.tuning`; the ideal
plant: :data:`TUNED_BANDWIDTH`; the ``lab`` plant: :data:`LAB_TUNED`). The
adaptive controllers estimate the thesis's θ = (m_platform, m_link,
m_bracket) (``parameters``: :data:`~prr_dyn.identification.parameters.THESIS_GROUPS`)
from θ̂(0) = :data:`THETA0`. These are the P-R-R's: on another mechanism a
controller given no gains uses its gain rule (:mod:`prr_dyn.control.gain_rule`).

The thesis's tables hold the maximum absolute errors of the experiments, in
the metric names of :mod:`prr_dyn.simulation.metrics`. The presets are
:class:`~prr_dyn.simulation.experiment.Experiment` objects like those of an
experiment file, with the P-R-R's analytic IK (4.4) instead of the generic one.
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.simulation import plants as _plants
from prr_dyn.simulation.experiment import Experiment, Payload, Setup
from prr_dyn.simulation.experiment import setup as _setup

__all__ = ["Experiment", "PRESETS", "get", "names", "Setup", "setup", "PAYLOAD_MASS", "PAYLOAD",
           "THESIS_TABLES", "THESIS_COORDINATES", "prr_inverse_kinematics", "payload_pi",
           "TUNED_BANDWIDTH", "LAB_TUNED", "THETA0", "prr_controllers"]

MM, DEG = 1e-3, np.pi / 180

#: kg: platform with payload 4.891 kg − platform 4.045 kg (ch. 5).
PAYLOAD_MASS = 4.891 - 4.045

#: Closed-loop bandwidth ω (rad/s) per controller chosen by ``prr-dyn tune
#: prr-tuning --controllers pid ct sync as adaptive`` on the ideal plant
#: (docs/controllers.md, each controller's "Tuned ω").
TUNED_BANDWIDTH = {"pid": 247.1, "ct": 286.4, "sync": 286.4, "as": 247.1, "adaptive": 247.1}

#: Controller options tuned on the ``lab`` plant (variation 0) by the one
#: tuning protocol (:mod:`prr_dyn.simulation.tuning`, ``prr-dyn tune
#: prr-tuning --plant lab --controllers pid ct sync as adaptive``) at the
#: identified parameters: the ``gains`` that ``scripts/identify_lab.py``
#: stored with them (:data:`prr_dyn.simulation.plants.LAB_FIT`; the fit and
#: the tuning alternate until the tuned PID and sync bandwidths are those
#: the fit ran at; docs/plant.md, "Identification").
LAB_TUNED = {c: dict(g) for c, g in _plants.LAB_FIT["gains"].items()}

#: θ̂(0) of the thesis's experiments (ch. 5.4): m_platform, m_link, m_bracket (kg).
THETA0 = (3.90, 0.32, 3.3)

_QUAD = [(5, 0), (40, 10), (60, 70), (30, 50), (5, 0)]


def _poses(points_mm_deg):
    return np.array([(x * MM, y * MM, p * DEG) for x, y, p in points_mm_deg])


#: The thesis's names of the P-R-R's task coordinates (prr.urdf's
#: ``<task coordinates="x y rz"/>``): the platform angle rz is its φ.
THESIS_COORDINATES = {"x": "x", "y": "y", "rz": "φ"}


def _table(cols, rows):
    """{controller: {metric: value}} from the printed row order
    x, y, φ, q1, q2, q3; keyed by the metric names of
    :mod:`prr_dyn.simulation.metrics` (φ is the model's rz)."""
    keys = ["max_abs_error_x_mm", "max_abs_error_y_mm", "max_abs_error_rz_deg",
            "max_abs_error_q1_mm", "max_abs_error_q2_mm", "max_abs_error_q3_mm"]
    return {c: dict(zip(keys, [r[i] for r in rows], strict=True)) for i, c in enumerate(cols)}


#: The thesis's tables of maximum absolute errors (mm, deg), keyed
#: (preset, payload) → (table label, {controller column: {metric: value}}).
THESIS_TABLES = {
    ("ch4-line", False): ("Table 4.2", _table(
        ["sync", "pid"], [(0.2126, 0.6930), (0.1519, 0.1928), (0.1210, 0.0519),
                          (0.3790, 0.6873), (0.2793, 0.5833), (0.0825, 0.1853)])),
    ("ch4-quad", False): ("Table 4.3", _table(
        ["sync", "pid"], [(0.1392, 0.6873), (0.1871, 0.6614), (0.0899, 0.1321),
                          (0.2455, 0.7043), (0.1463, 0.5998), (0.2618, 0.5601)])),
    ("ch5-line", False): ("Table 5.2", _table(
        ["as", "adaptive", "pid"], [(0.0701, 0.2053, 0.1946), (0.0402, 0.1094, 0.1015),
                                 (0.0021, 0.0231, 0.0158), (0.2120, 0.6720, 0.6763),
                                 (0.1313, 0.3584, 0.3933), (0.0671, 0.2463, 0.2642)])),
    ("ch5-quad", False): ("Table 5.4", _table(
        ["as", "adaptive", "pid"], [(0.3207, 0.4249, 0.7523), (0.3107, 0.5696, 0.7352),
                                 (0.1403, 0.1356, 0.1454), (0.2785, 0.4910, 0.7261),
                                 (0.3220, 0.2959, 0.6851), (0.1213, 0.5237, 0.6043)])),
    ("ch5-line", True): ("Table 5.5", _table(
        ["as", "adaptive", "pid"], [(0.3929, 0.5855, 0.7862), (0.2429, 0.3813, 0.4874),
                                 (0.0717, 0.0903, 0.1139), (0.2774, 0.4757, 0.7993),
                                 (0.2808, 0.4313, 0.5487), (0.1269, 0.2504, 0.2422)])),
    ("ch5-quad", True): ("Table 5.6", _table(
        ["as", "adaptive", "pid"], [(0.4223, 0.9073, 0.8016), (0.2430, 0.4391, 0.8549),
                                 (0.0963, 0.1077, 0.1325), (0.4408, 0.5997, 0.8663),
                                 (0.4833, 0.5439, 0.6954), (0.3366, 0.8414, 0.6878)])),
}

#: Table 6.1 of ch. 6 gives specifications of the sample controllers, not
#: errors; the convex synchronized controller reports against it.
CH6_NOTE = ("Table 6.1 (ch. 6) lists specifications (ϕ_PPA, ϕ_ST, ϕ_R) of the sample "
            "controllers, not maximum errors: see `--controller cs`.")


def prr_inverse_kinematics(mech):
    """pose → q_a by the P-R-R's analytic IK (4.4), geometry of ``mech``."""
    from prr_dyn.thesis import prr
    geom = prr.geometry(mech)
    return lambda pose: prr.inverse_kinematics(geom, pose)


def cs_design_inputs(mech, experiment, reference=None, **bounds):
    """The ch. 6 design inputs of a P-R-R preset
    (:func:`prr_dyn.thesis.ch6_inputs.thesis_inputs`): the ``design_inputs``
    option of the presets' ``cs`` controller."""
    from prr_dyn.thesis import ch6_inputs  # same layer; it imports this module
    return ch6_inputs.thesis_inputs(mech, experiment, reference, **bounds)


def prr_controllers(**extra) -> dict:
    """The :class:`Experiment` fields every P-R-R experiment shares (the
    presets and the estimator studies on other P-R-R paths): the tuned
    gains (``controllers``, source ``tuned``; ``plant_controllers`` of the
    ``lab`` plant) and the thesis's θ with its θ̂(0) (module docstring);
    ``extra``: further controllers' entries (e.g. the presets' ``cs`` design inputs)."""
    from prr_dyn.identification.parameters import THESIS_GROUPS
    return {"controllers": {c: {"bandwidth": w} for c, w in TUNED_BANDWIDTH.items()} | extra,
            "gains_source": "tuned", "plant_controllers": {"lab": LAB_TUNED},
            "parameters": dict(THESIS_GROUPS),
            "theta0": dict(zip(THESIS_GROUPS, THETA0, strict=True))}


def _preset(name, title, section, vertices, v_max, a_max, **kw) -> Experiment:
    """A P-R-R preset: analytic IK (4.4), the ch. 5 payload where the thesis
    has one, the thesis's tables, the tuned gains, the thesis's θ and the thesis's ch. 6
    design inputs for ``cs``."""
    tables = {p: THESIS_TABLES[(name, p)] for p in (False, True) if (name, p) in THESIS_TABLES}
    payload = PAYLOAD if kw.get("payload_variant") else None
    return Experiment(name, title, section, vertices, v_max, a_max, model="prr", payload=payload,
                      ik=prr_inverse_kinematics, tables=tables, source="preset",
                      **prr_controllers(cs={"design_inputs": cs_design_inputs}), **kw)


#: ch. 5's payload: a point mass at the platform centre.
PAYLOAD = Payload("platform_center", (0.0, 0.0, 0.0), PAYLOAD_MASS)

PRESETS = {
    "ch4-line": _preset("ch4-line", "straight line, PID vs synchronized", "4.4.1",
                        _poses([(5, 0, 45), (40, 10, 45.04)]), 0.16, 80.0, duration=1.5),
    "ch4-quad": _preset("ch4-quad", "quadrangle, PID vs synchronized", "4.4.2",
                        _poses([(x, y, 44.3) for x, y in _QUAD]), 0.16, 80.0, dwell=0.5),
    "ch5-line": _preset("ch5-line", "straight line, A-S vs adaptive vs PID", "5.4.1 / 5.4.3",
                        _poses([(0, 0, 44.33), (5, 3, 45.03)]), 0.261, 124.0, duration=0.2,
                        payload_variant=True),
    "ch5-quad": _preset("ch5-quad", "quadrangle, A-S vs adaptive vs PID", "5.4.2 / 5.4.4",
                        _poses([(x, y, 44.3) for x, y in _QUAD]), 0.2, 100.0, dwell=0.2,
                        payload_variant=True),
    "ch6-step": _preset("ch6-step", "y step, convex synchronized", "6.4",
                        _poses([(0, 0, 45), (0, 30, 45)]), 0.16, 80.0, duration=0.5,
                        notes=CH6_NOTE),
    # the one tuning protocol's path (prr_dyn.simulation.tuning), not a thesis experiment
    "prr-tuning": _preset("prr-tuning", "tuning triangle (not a thesis experiment)", "–",
                          _poses([(15, 10, 45), (55, 25, 45.5), (25, 60, 44.5), (15, 10, 45)]),
                          0.2, 100.0, dwell=0.3,
                          notes="The path of the one tuning protocol: it spans the presets' "
                                "workspace and speeds without being one of them."),
}


def names() -> list:
    return list(PRESETS)


def get(name: str) -> Experiment:
    if name not in PRESETS:
        raise InputValueError(f"unknown experiment {name!r} (known: {', '.join(PRESETS)})")
    return PRESETS[name]


def payload_pi(mech, mass: float = PAYLOAD_MASS) -> np.ndarray:
    """π of the P-R-R with ``mass`` (kg) at the platform centre."""
    return Payload(PAYLOAD.link, PAYLOAD.point, mass).pi(mech)


def setup(name, *, payload: bool = False, mech=None, dt: float = 1e-3,
          profile: str = "trapezoid", j_max: float | None = None, plant=None) -> Setup:
    """Build the reference (through (4.4)) and plant of preset ``name``
    (:func:`prr_dyn.simulation.experiment.setup`). ``payload`` only where the
    thesis has it (ch5-*): :class:`InputValueError` otherwise."""
    return _setup(get(name) if isinstance(name, str) else name, payload=payload, mech=mech, dt=dt,
                  profile=profile, j_max=j_max, plant=plant)
