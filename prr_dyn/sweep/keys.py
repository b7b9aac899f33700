"""The runs of a sweep, their keys, and the seeds and plants derived from them.

A run is named by its canonical parameters (:class:`RunSpec`: experiment,
payload, controller, options, plant, replicate, explicit variation). Its
**key** is a stable hash of them: the first 16 hex digits of the SHA-256
of their canonical JSON (sorted keys, no whitespace). What is random in a
run derives from hashes of its fields, never from the order in which runs
are listed, grouped or executed, so a run gives the same numbers bit for
bit on one thread, on many, or on a distributed cluster:

* the **encoder noise seed** from (experiment, payload, replicate,
  variation): the same for every controller, gain and plant profile at
  that replicate, so comparisons between them are paired (same noise
  sequence, :mod:`prr_dyn.simulation.statistics`);
* the **plant variation** (the random draw of the profile,
  :func:`prr_dyn.simulation.plants.plant_profile`), when the spec gives
  none, from (plant, replicate): replicate r is the same physical plant
  draw in every experiment and under every controller.

Grid mode lists every combination; random mode draws ``draws``
combinations, draw i from ``numpy.random.default_rng([seed, i])`` (so
adding draws keeps the earlier ones), each repeated over the replicates.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["RunSpec", "stable_hash", "expand"]

#: Noise seeds and variation numbers are hashes reduced to these ranges.
SEED_RANGE = 2 ** 63
VARIATION_RANGE = 2 ** 31


def stable_hash(fields: dict) -> int:
    """A 64-bit integer from the canonical JSON of ``fields`` (SHA-256): the
    same on every machine, Python version and process (unlike ``hash``)."""
    text = json.dumps(fields, sort_keys=True, separators=(",", ":"))
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "big")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep (module docstring). ``options``: sorted
    ((name, value), ...) of the controller options; ``variation``: the
    plant variation the spec gives, or None (derived); ``duration``: the
    reference cut to its first ``duration`` s, or None (whole)."""
    experiment: str
    payload: bool
    controller: str
    options: tuple
    plant: str
    replicate: int
    variation: int | None = None
    duration: float | None = None

    def fields(self) -> dict:
        out = {"experiment": self.experiment, "payload": self.payload, "controller": self.controller,
               "options": dict(self.options), "plant": self.plant, "replicate": self.replicate,
               "variation": self.variation}
        if self.duration is not None:       # runs cut short are other runs (absent: the whole run)
            out["duration"] = self.duration
        return out

    @property
    def key(self) -> str:
        """16 hex digits naming the run."""
        return f"{stable_hash(self.fields()):016x}"

    @property
    def noise_seed(self) -> int:
        return stable_hash({"noise": [self.experiment, self.payload, self.replicate,
                                      self.variation]}) % SEED_RANGE

    @property
    def plant_variation(self) -> int:
        if self.variation is not None:
            return self.variation
        return stable_hash({"variation": [self.plant, self.replicate]}) % VARIATION_RANGE

    def row(self) -> dict:
        """The run's key fields as table columns (options as JSON and one
        ``option.<name>`` column each)."""
        out = {"key": self.key, "experiment": self.experiment, "payload": self.payload,
               "controller": self.controller,
               "options": json.dumps(dict(self.options), sort_keys=True),
               "plant": self.plant, "variation": self.plant_variation, "replicate": self.replicate,
               "noise_seed": self.noise_seed}
        out.update({f"option.{k}": v for k, v in self.options})
        return out


def _grid_options(axes: dict) -> list:
    names = list(axes)
    return [tuple(zip(names, combo, strict=True)) for combo in itertools.product(*(axes[n] for n in names))]


def _draw(rng, axis):
    from prr_dyn.sweep.spec import Range
    if isinstance(axis, Range):
        kind, lo, hi = axis
        return float(rng.uniform(lo, hi)) if kind == "uniform" else \
            float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
    return axis[int(rng.integers(len(axis)))]


def _replicated(spec, combos) -> list:
    variations = spec.variations if spec.variations is not None else (None,)
    return [RunSpec(e, p, c, o, pl, r, v, spec.duration) for (e, p, c, o, pl) in combos
            for v in variations for r in spec.seeds]


def expand(spec) -> list:
    """Every :class:`RunSpec` of ``spec`` (a :class:`~prr_dyn.sweep.spec.Spec`),
    in the spec's order (module docstring)."""
    if spec.mode == "grid":
        combos = [(e, p, c, o, pl) for e in spec.experiments for p in spec.payloads
                  for c in spec.controllers for o in _grid_options(spec.gains.get(c, {}))
                  for pl in spec.plants]
        return _replicated(spec, combos)
    combos = []
    for i in range(spec.draws):
        rng = np.random.default_rng([spec.seed, i])
        e = _draw(rng, spec.experiments)
        p = _draw(rng, spec.payloads)
        c = _draw(rng, spec.controllers)
        o = tuple((n, _draw(rng, a)) for n, a in spec.gains.get(c, {}).items())
        combo = (e, p, c, o, _draw(rng, spec.plants))
        if combo not in combos:          # a combination drawn twice is one run
            combos.append(combo)
    return _replicated(spec, combos)
