"""The sweep specification (YAML): what ``prr-dyn sweep SPEC.yaml`` runs.

The schema (docs/sweeps.md has it with examples)::

    experiment: ch5-line            # or experiments: [...]; presets, shipped files or paths (relative to the spec)
    controllers: [as, adaptive]     # or controller: as; registered controller names
    gains:                          # optional: per controller, option -> value | [values]
                                    #   | {uniform|log_uniform: [lo, hi]}
      as: {bandwidth: [100, 200]}
    payload: false                  # or payloads: [false, true] (experiments with a payload variant)
    plant: ideal                    # or plants: [...]; plant profile names (prr_dyn.simulation.plants)
    variations: null                # optional: int K (variations 0..K-1) or a list; default one per seed, from its key
    seeds: 4                        # int N (replicates 0..N-1) or a list of replicate numbers
    mode: grid                      # grid (every combination) or random (draws combinations)
    draws: 20                       # random only: number of drawn combinations
    seed: 0                         # random only: the draw's seed
    metrics: [max_joint_error_mm]   # optional: metrics summarised and plotted (default max_joint_error_<unit>)
    duration: null                  # optional: s, every run cut to its first `duration` s

Singular and plural spellings (``experiment``/``experiments``) are the same
field; giving both is an error. Every field is checked when the spec is
read; an error (:class:`~prr_dyn.errors.SweepSpecError`) names the file and
the field: an unknown key, a wrong type, an empty list, an unknown
controller or plant profile, a continuous range in a grid.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

from prr_dyn.errors import SweepSpecError
from prr_dyn.safe_yaml import read_yaml

__all__ = ["Spec", "Range", "load", "parse", "KEYS", "DEFAULT_METRICS"]

#: Field name -> its plural/singular alias (the same field).
ALIASES = {"experiment": "experiments", "controller": "controllers", "payload": "payloads",
           "plant": "plants"}
#: Every accepted top-level key.
KEYS = tuple(ALIASES) + tuple(ALIASES.values()) + ("gains", "variations", "seeds", "mode", "draws",
                                                    "seed", "metrics", "duration")
#: Metrics summarised and plotted when the spec names none: None stands for
#: the runs' ``max_joint_error_<unit>`` (the largest max-abs joint error over
#: the actuated joints of each kind: mm prismatic, deg revolute).
DEFAULT_METRICS = None
RANGES = ("uniform", "log_uniform")


class Range(NamedTuple):
    """A continuous gain range of a random sweep: ``kind`` "uniform" or
    "log_uniform" (uniform in the logarithm), bounds lo < hi."""
    kind: str
    lo: float
    hi: float


@dataclass(frozen=True)
class Spec:
    """A checked sweep specification (module docstring). ``gains``:
    {controller: {option: axis}}, an axis a tuple of values or a
    :class:`Range`; ``variations``: tuple of
    variation numbers or None (derived from each run's key); ``seeds``: the
    replicate numbers; ``base``: the folder relative experiment paths are
    read from; ``duration``: s, or None (whole runs)."""
    experiments: tuple
    controllers: tuple
    plants: tuple
    seeds: tuple
    payloads: tuple = (False,)
    gains: dict = field(default_factory=dict)
    variations: tuple | None = None
    mode: str = "grid"
    draws: int | None = None
    seed: int = 0
    metrics: tuple | None = DEFAULT_METRICS
    duration: float | None = None
    base: Path = Path(".")
    source: str = "<spec>"


def _err(source, name, msg):
    return SweepSpecError(f"sweep spec {source}: field '{name}': {msg}")


def _int(source, name, v, lo):
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise _err(source, name, f"must be an integer >= {lo}, got {v!r}")
    return v


def _list(source, name, v, item):
    """A scalar or non-empty list of items, each checked by ``item(name, x)``."""
    vals = v if isinstance(v, list) else [v]
    if not vals:
        raise _err(source, name, "is an empty list")
    out = tuple(item(f"{name}[{i}]" if isinstance(v, list) else name, x) for i, x in enumerate(vals))
    if len(set(out)) != len(out):
        raise _err(source, name, f"lists a value twice: {list(out)}")
    return out


def _pick(source, doc, name):
    plural = ALIASES[name]
    if name in doc and plural in doc:
        raise _err(source, name, f"give either '{name}' or '{plural}', not both")
    return (name, doc[name]) if name in doc else (plural, doc.get(plural))


def _axis(source, name, v, mode):
    """One gain option: a value, a list of values or a continuous range."""
    def number_or_word(n, x):
        if isinstance(x, bool) or isinstance(x, (int, float, str)) or x is None:
            return x
        raise _err(source, n, f"must be a number, a word or null, got {x!r}")
    if isinstance(v, dict):
        if len(v) != 1 or next(iter(v)) not in RANGES:
            raise _err(source, name, f"a range is {{uniform: [lo, hi]}} or {{log_uniform: [lo, hi]}}, got {v!r}")
        kind, lohi = next(iter(v.items()))
        if mode != "random":
            raise _err(source, name, f"a {kind} range needs mode: random (a grid takes a list of values)")
        ok = isinstance(lohi, list) and len(lohi) == 2 and all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in lohi)
        if not ok or not lohi[0] < lohi[1] or (kind == "log_uniform" and lohi[0] <= 0):
            raise _err(source, f"{name}.{kind}", f"must be [lo, hi] with lo < hi"
                       f"{' and lo > 0' if kind == 'log_uniform' else ''}, got {lohi!r}")
        return Range(kind, float(lohi[0]), float(lohi[1]))
    return _list(source, name, v, number_or_word)


def parse(doc, *, source: str = "<spec>", base: Path = Path(".")) -> Spec:
    """A :class:`Spec` from the parsed YAML ``doc`` (module docstring)."""
    from prr_dyn.control import registry
    from prr_dyn.simulation.plants import profile_names
    if not isinstance(doc, dict):
        raise SweepSpecError(f"sweep spec {source}: must be a mapping of fields, got "
                             f"{type(doc).__name__}")
    for k in doc:
        if k not in KEYS:
            raise _err(source, k, f"unknown key (known: {', '.join(KEYS)})")
    mode = doc.get("mode", "grid")
    if mode not in ("grid", "random"):
        raise _err(source, "mode", f"must be 'grid' or 'random', got {mode!r}")

    def word(n, x):
        if not isinstance(x, str) or not x:
            raise _err(source, n, f"must be a non-empty string, got {x!r}")
        return x

    def flag(n, x):
        if not isinstance(x, bool):
            raise _err(source, n, f"must be true or false, got {x!r}")
        return x

    got = {}
    for name in ("experiment", "controller", "plant"):
        key, v = _pick(source, doc, name)
        if v is None:
            raise _err(source, key, "is required")
        got[name] = _list(source, key, v, word)
    key, v = _pick(source, doc, "payload")
    payloads = (False,) if v is None else _list(source, key, v, flag)
    known = registry.names()
    for c in got["controller"]:
        if c not in known:
            raise _err(source, "controllers", f"unknown controller {c!r} (known: {', '.join(known)})")
    profiles = profile_names()
    for p in got["plant"]:
        if p not in profiles:
            raise _err(source, "plants", f"unknown plant profile {p!r} (known: {', '.join(profiles)})")
    if "seeds" not in doc:
        raise _err(source, "seeds", "is required (an integer N or a list of replicate numbers)")
    s = doc["seeds"]
    seeds = tuple(range(_int(source, "seeds", s, 1))) if not isinstance(s, list) else \
        _list(source, "seeds", s, lambda n, x: _int(source, n, x, 0))
    variations = None
    if doc.get("variations") is not None:
        v = doc["variations"]
        variations = tuple(range(_int(source, "variations", v, 1))) if not isinstance(v, list) else \
            _list(source, "variations", v, lambda n, x: _int(source, n, x, 0))
    from prr_dyn.control import registry
    gains = {}
    g = doc.get("gains") or {}
    if not isinstance(g, dict):
        raise _err(source, "gains", f"must map controller names to options, got {g!r}")
    for c, opts in g.items():
        if c not in got["controller"]:
            raise _err(source, f"gains.{c}", f"{c!r} is not one of the sweep's controllers "
                       f"{list(got['controller'])}")
        if not isinstance(opts, dict) or not opts:
            raise _err(source, f"gains.{c}", f"must map option names to values, got {opts!r}")
        known = registry.option_names(c) if c in registry.CONTROLLERS else None
        for o in opts:
            if not (isinstance(o, str) and o.isidentifier()):
                raise _err(source, f"gains.{c}", f"option name {o!r} is not an identifier")
            if known is not None and o not in known:
                raise _err(source, f"gains.{c}.{o}", f"unknown option of {c} (known: {', '.join(known)})")
        gains[c] = {o: _axis(source, f"gains.{c}.{o}", v, mode) for o, v in sorted(opts.items())}
    draws = None
    if mode == "random":
        if "draws" not in doc:
            raise _err(source, "draws", "is required with mode: random")
        draws = _int(source, "draws", doc["draws"], 1)
    elif "draws" in doc:
        raise _err(source, "draws", "is only for mode: random")
    seed = _int(source, "seed", doc.get("seed", 0), 0)
    metrics = DEFAULT_METRICS if doc.get("metrics") is None else _list(source, "metrics",
                                                                       doc["metrics"], word)
    duration = doc.get("duration")
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, (int, float))
                                 or not 0 < duration < float("inf")):
        raise _err(source, "duration", f"must be a number of seconds > 0, got {duration!r}")
    return Spec(got["experiment"], got["controller"], got["plant"], seeds, payloads, gains,
                variations, mode, draws, seed, metrics,
                None if duration is None else float(duration), Path(base), source)


def load(path) -> Spec:
    """Read and check a sweep spec file (YAML, parsed safely)."""
    path = Path(path)
    doc = read_yaml(path, SweepSpecError, f"sweep spec {str(path)!r}")
    return parse(doc, source=repr(str(path)), base=path.parent)
