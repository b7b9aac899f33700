"""Experiment files: an :class:`~prr_dyn.simulation.experiment.Experiment` in YAML.

The schema (docs/experiments.md has it with an example)::

    name: stewart-6dof                 # optional, default the file's stem
    title: heave, sway and roll        # optional
    model: stewart                     # built-in name or URDF path (relative to this file)
    yaml: null                         # optional Extended-URDF side file (relative)
    allow_outside_limits: false        # optional: accept an assembly outside the joint limits
    units: {length: mm, angle: deg}    # of the vertices only; default m, rad
    coordinates: [x, y, z, rx, ry, rz] # the columns of the vertices: the model's task coordinates
    vertices:                          # k >= 2 poses, one list of m numbers each
      - [0, 0, 600, 0, 0, 0]
      - [20, 0, 620, 0, 0, 5]
    limits: {v_max: 0.05, a_max: 0.5, omega_max: 0.5, alpha_max: 5}   # SI; omega/alpha optional
    dwell: 0.2                         # s after each arrival (default 0)
    duration: null                     # s (default: end of the last dwell)
    payload: {link: platform, point: [0, 0, 0.02], mass: 5.0, inertia: null}   # optional, always in the plant
    parameters:                        # optional: θ of the adaptive controllers
      m_platform: [platform]           # group name: links sharing one mass (kg) ...
      m_rod: {links: [rod_1, rod_2], initial: 1.2}   # ... optionally with θ̂(0) (kg)
    # or  parameters: full             # 10 inertial parameters per body
    controllers:                       # optional: options per controller (prr-dyn run --set wins)
      ct: {bandwidth: 300}             # e.g. the bandwidths prr-dyn tune chose on a tuning path
      cs: {ppa_bound: 0.05, band: 7.0e-6, settle_after: 0.03}   # the C-S bounds: %, m, s

Every field is checked when the file is read, and an error
(:class:`~prr_dyn.errors.ExperimentFileError`) names the file and the
field: an unknown key, a wrong type, a non-positive limit, vertices of the
wrong length. Whether ``coordinates`` are the model's task coordinates
(its ``<task>`` element; without one the error says which element to add)
and whether the path stays in the workspace are checked when it is mapped
to joint space (:func:`prr_dyn.simulation.experiment.setup`: the inverse
kinematics and the joint limits). A ``payload`` is in the plant of every
run of the file, and the run's ``payload`` flag says true.

The bounds of the convex synchronized design (``controllers.cs``:
``ppa_bound`` % of the design step, ``band`` m and ``settle_after`` s of
ST, ``r_bound`` of R) are checked to be numbers > 0 (``settle_after``
≥ 0); without them the design scales the thesis's
(:mod:`prr_dyn.control.convex.inputs`, docs/controllers.md, "cs").

Files shipped with prr-dyn (``prr_dyn/experiment_files/*.yaml``) are found
by their stem, :func:`shipped`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from prr_dyn.errors import ExperimentFileError
from prr_dyn.safe_yaml import read_yaml
from prr_dyn.simulation.experiment import DEFAULT_ALPHA_MAX, DEFAULT_OMEGA_MAX, Experiment, Payload

__all__ = ["load", "parse", "shipped", "KEYS"]

#: The top-level keys of an experiment file (anything else is refused).
KEYS = ("name", "title", "model", "yaml", "allow_outside_limits", "units", "coordinates", "vertices", "limits", "dwell",
        "duration", "payload", "parameters", "controllers", "notes")
LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}
ANGLE_UNITS = {"rad": 1.0, "deg": np.pi / 180}
TASK_NAMES = ("x", "y", "z", "rx", "ry", "rz")
#: The bounds of the cs design an experiment file may set (``controllers.cs``),
#: each a number > 0 (``settle_after`` >= 0): PPA %, ST band m, ST time s, R ratio.
CS_BOUNDS = {"ppa_bound": "positive", "band": "positive", "settle_after": "nonnegative",
             "r_bound": "positive"}


def shipped() -> dict:
    """{stem: path} of the experiment files shipped in ``prr_dyn/experiment_files``."""
    root = Path(__file__).resolve().parent.parent / "experiment_files"
    return {p.stem: p for p in sorted(root.glob("*.yaml"))}


def load(path) -> Experiment:
    """Read and validate an experiment file."""
    path = Path(path)
    doc = read_yaml(path, ExperimentFileError, f"experiment file {str(path)!r}")
    return parse(doc, source=str(path), base=path.parent, default_name=path.stem)


class _Fields:
    """Typed access to a mapping, errors naming ``<source>: field '<path>'``."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, why: str):
        raise ExperimentFileError(f"experiment file {self.source!r}: field {field!r}: {why}")

    def mapping(self, value, field: str, keys) -> dict:
        if not isinstance(value, dict):
            self.fail(field, f"must be a mapping, got {type(value).__name__}")
        unknown = [k for k in value if k not in keys]
        if unknown:
            self.fail(f"{field}.{unknown[0]}" if field else str(unknown[0]),
                      f"unknown key (known: {', '.join(keys)})")
        return value

    def number(self, value, field: str, *, positive=False, nonnegative=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(field, f"must be a number, got {value!r}")
        v = float(value)
        if not np.isfinite(v):
            self.fail(field, f"must be finite, got {value!r}")
        if positive and not v > 0:
            self.fail(field, f"must be > 0, got {value!r}")
        if nonnegative and not v >= 0:
            self.fail(field, f"must be >= 0, got {value!r}")
        return v

    def text(self, value, field: str) -> str:
        if not isinstance(value, str) or not value:
            self.fail(field, f"must be a non-empty string, got {value!r}")
        return value

    def vector(self, value, field: str, n: int | None = None) -> np.ndarray:
        if not isinstance(value, (list, tuple)):
            self.fail(field, f"must be a list of numbers, got {value!r}")
        if n is not None and len(value) != n:
            self.fail(field, f"must have {n} entries, got {len(value)}")
        return np.array([self.number(v, f"{field}[{k}]") for k, v in enumerate(value)])


def _model_path(f: _Fields, value, field: str, base: Path | None) -> str:
    from prr_dyn.model.mechanism import BUILTIN
    name = f.text(value, field)
    if name in BUILTIN:
        return name
    p = Path(name)
    if not p.is_absolute() and base is not None:
        p = base / p
    if not p.is_file():
        f.fail(field, f"{name!r} is neither a built-in model ({', '.join(BUILTIN)}) nor an "
                      "existing file")
    return str(p)


def _vertices(f: _Fields, doc: dict):
    """(k × m vertices in SI, coordinate names)."""
    units = f.mapping(doc.get("units") or {}, "units", ("length", "angle"))
    length, angle = units.get("length", "m"), units.get("angle", "rad")
    if length not in LENGTH_UNITS:
        f.fail("units.length", f"must be one of {list(LENGTH_UNITS)}, got {length!r}")
    if angle not in ANGLE_UNITS:
        f.fail("units.angle", f"must be one of {list(ANGLE_UNITS)}, got {angle!r}")
    coords = doc["coordinates"]
    if not isinstance(coords, list) or not coords or \
            any(c not in TASK_NAMES for c in coords) or len(set(coords)) != len(coords):
        f.fail("coordinates", f"must be distinct names from {list(TASK_NAMES)}, got {coords!r}")
    V = doc["vertices"]
    if not isinstance(V, list) or len(V) < 2:
        f.fail("vertices", f"must be a list of at least 2 poses, got {V!r}")
    X = np.array([f.vector(v, f"vertices[{k}]", len(coords)) for k, v in enumerate(V)])
    scale = np.array([ANGLE_UNITS[angle] if c.startswith("r") else LENGTH_UNITS[length]
                      for c in coords])
    return X * scale[None, :], tuple(coords)


def _payload(f: _Fields, value) -> Payload | None:
    if value is None:
        return None
    p = f.mapping(value, "payload", ("link", "point", "mass", "inertia"))
    for k in ("link", "mass"):
        if k not in p:
            f.fail(f"payload.{k}", "missing")
    inertia = None
    if p.get("inertia") is not None:
        rows = p["inertia"]
        if not isinstance(rows, list) or len(rows) != 3:
            f.fail("payload.inertia", "must be a 3 × 3 list of numbers (kg m²)")
        inertia = np.array([f.vector(r, f"payload.inertia[{k}]", 3) for k, r in enumerate(rows)])
    point = tuple(f.vector(p.get("point", [0, 0, 0]), "payload.point", 3))
    return Payload(f.text(p["link"], "payload.link"), point,
                   f.number(p["mass"], "payload.mass", positive=True), inertia)


def _parameters(f: _Fields, value):
    if value is None:
        return None, None
    if value == "full":
        return "full", None
    if not isinstance(value, dict) or not value:
        f.fail("parameters", f"must be 'full' or a mapping group → links, got {value!r}")
    groups, theta0 = {}, {}
    for name, spec in value.items():
        field = f"parameters.{name}"
        if isinstance(spec, dict):
            spec = f.mapping(spec, field, ("links", "initial"))
            if "initial" in spec:
                theta0[name] = f.number(spec["initial"], f"{field}.initial", nonnegative=True)
            spec = spec.get("links")
        if isinstance(spec, str):
            spec = [spec]
        if not isinstance(spec, list) or not spec or not all(isinstance(s, str) for s in spec):
            f.fail(field, f"must name one or more links, got {spec!r}")
        groups[str(name)] = tuple(spec)
    return groups, theta0 or None


def _controllers(f: _Fields, value) -> dict:
    from prr_dyn.control import registry
    from prr_dyn.errors import InputValueError
    if value is None:
        return {}
    if not isinstance(value, dict):
        f.fail("controllers", f"must be a mapping controller → options, got {value!r}")
    out = {}
    for name, opts in value.items():
        if not isinstance(opts, dict) or not all(isinstance(k, str) for k in opts):
            f.fail(f"controllers.{name}", f"must be a mapping option → value, got {opts!r}")
        if "bandwidth" in opts:
            f.number(opts["bandwidth"], f"controllers.{name}.bandwidth", positive=True)
        if name == "cs":
            for key, kind in CS_BOUNDS.items():
                if key in opts:
                    f.number(opts[key], f"controllers.cs.{key}", positive=kind == "positive",
                             nonnegative=kind == "nonnegative")
        if name in registry.CONTROLLERS:         # the controller's typed options (names and kinds)
            try:
                registry.options(name, opts)
            except InputValueError as exc:
                f.fail(f"controllers.{name}", str(exc))
        out[str(name)] = dict(opts)
    return out


def parse(doc, *, source: str = "<experiment>", base: Path | None = None,
          default_name: str = "experiment") -> Experiment:
    """An :class:`Experiment` from a parsed YAML document (a mapping)."""
    f = _Fields(source)
    doc = f.mapping(doc, "", KEYS)
    for k in ("model", "coordinates", "vertices", "limits"):
        if k not in doc:
            f.fail(k, "missing")
    model = _model_path(f, doc["model"], "model", base)
    side = None if doc.get("yaml") is None else _model_path(f, doc["yaml"], "yaml", base)
    allow = doc.get("allow_outside_limits", False)
    if not isinstance(allow, bool):
        f.fail("allow_outside_limits", f"must be true or false, got {allow!r}")
    vertices, coords = _vertices(f, doc)
    lim = f.mapping(doc["limits"], "limits", ("v_max", "a_max", "omega_max", "alpha_max"))
    for k in ("v_max", "a_max"):
        if k not in lim:
            f.fail(f"limits.{k}", "missing")
    get = lambda k, d: f.number(lim.get(k, d), f"limits.{k}", positive=True)  # noqa: E731
    dwell = f.number(doc.get("dwell", 0.0), "dwell", nonnegative=True)
    duration = None if doc.get("duration") is None else f.number(doc["duration"], "duration",
                                                                 positive=True)
    groups, theta0 = _parameters(f, doc.get("parameters"))
    name = f.text(doc.get("name", default_name), "name")
    return Experiment(name, str(doc.get("title", name)), "–", vertices, get("v_max", None),
                      get("a_max", None), dwell, duration, notes=str(doc.get("notes", "")),
                      model=model, yaml=side, allow_outside_limits=allow, payload=_payload(f, doc.get("payload")),
                      parameters=groups, theta0=theta0,
                      omega_max=get("omega_max", DEFAULT_OMEGA_MAX),
                      alpha_max=get("alpha_max", DEFAULT_ALPHA_MAX), source=source,
                      coordinates=coords, controllers=_controllers(f, doc.get("controllers")))
