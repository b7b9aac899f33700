"""What a worker does with a group of runs: one ``simulate_batch`` call.

A **group** is a list of :class:`~prr_dyn.sweep.keys.RunSpec` of one
experiment and one controller; they differ in payload, gains, plant
profile and variation, and encoder noise seed, which
:func:`~prr_dyn.simulation.batch.simulate_batch` takes per run, so the
group runs through the compiled batch in one call. Options that change
the law's structure (e.g. ``feedforward``: ``hold`` or ``sample``) cannot
share a batch: the group is then run as one batch per option
set (simulate_batch checks the structure before any compiled call).

Each worker process keeps its mechanisms and experiment setups (and so the
compiled libraries, loaded from the compile cache ``$PRR_DYN_CACHE``) for
its lifetime. :func:`run_group` returns one row per run: the run's key
fields (:meth:`RunSpec.row`) and its metrics
(:func:`prr_dyn.simulation.metrics.compute`, e.g. ``max_joint_error_mm``;
a list ``name`` becomes ``name_1`` … ``name_k``); its ``payload`` field is
true whenever a payload is in the plant (``--payload`` of a preset, or the
experiment file's payload).
"""
from __future__ import annotations

import dataclasses
import os
import threading
from pathlib import Path

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["run_group", "setup_of", "mechanism_of", "truncated"]

_SETUPS: dict = {}
_MECHS: dict = {}
#: One group at a time per process: the compiled functions' buffers are
#: shared (a worker with several threads would otherwise write into them
#: from two tasks at once); a batch uses its own threads inside.
_LOCK = threading.Lock()


def truncated(st, duration: float | None):
    """``st`` (a :class:`~prr_dyn.simulation.experiment.Setup`) with its
    reference cut to its first ``duration`` s (unchanged if shorter or None)."""
    r = st.reference
    n = len(r) if duration is None else min(len(r), int(round(duration / st.dt)) + 1)
    if n == len(r):
        return st
    cut = {f.name: getattr(r, f.name)[:n] for f in dataclasses.fields(r) if f.name != "task"}
    return dataclasses.replace(st, reference=dataclasses.replace(r, **cut))


def mechanism_of(model: str, yaml=None, allow_outside_limits: bool = False):
    """The mechanism of ``model`` (and side file ``yaml``), loaded once per
    process, so that its symbolic and compiled functions are built once."""
    from prr_dyn.model import mechanism
    key = (model, yaml, allow_outside_limits)
    if key not in _MECHS:
        _MECHS[key] = mechanism.load(model, yaml, allow_outside_limits=allow_outside_limits)
    return _MECHS[key]


def setup_of(experiment: str, payload: bool, base: str = ".", duration: float | None = None):
    """The :class:`~prr_dyn.simulation.experiment.Setup` of ``experiment``
    (a preset, a shipped file, or a path relative to ``base``), cut to
    ``duration`` s (:func:`truncated`), built once per process; setups of
    one model share the mechanism (:func:`mechanism_of`)."""
    from prr_dyn.simulation import experiment as experiments
    key = (experiment, bool(payload), str(base), duration)
    if key not in _SETUPS:
        path = Path(base) / experiment
        exp = experiments.resolve(str(path) if path.is_file() else experiment)
        mech = mechanism_of(exp.model, exp.yaml, exp.allow_outside_limits)
        _SETUPS[key] = truncated(experiments.setup(exp, payload=payload, mech=mech), duration)
    return _SETUPS[key]


def _batch(runs, base, threads):
    from prr_dyn.control.registry import layered_options
    from prr_dyn.simulation.batch import simulate_batch
    from prr_dyn.simulation.plants import plant_profile
    st = setup_of(runs[0].experiment, False, base, runs[0].duration)
    plants = [plant_profile(setup_of(r.experiment, r.payload, base, r.duration), r.plant,
                            r.plant_variation) for r in runs]
    # the experiment's gains, each plant's tuned ones unless the run sets gains (as `prr-dyn run --plant`)
    options = [layered_options(r.controller, st.experiment, r.plant, dict(r.options))[0]
               for r in runs]
    return simulate_batch(st, runs[0].controller, seeds=[r.noise_seed for r in runs],
                          controller_options=options, plants=plants, threads=threads)


def _rows(runs, b, base) -> list:
    out = []
    for i, r in enumerate(runs):
        row = r.row()
        row["payload"] = setup_of(r.experiment, r.payload, base, r.duration).payload
        m = {k: v[i] for k, v in b.metrics.items()}
        for k, v in m.items():
            if np.ndim(v) == 0:
                row[k] = float(v)
            else:
                row.update({f"{k}_{j + 1}": float(x) for j, x in enumerate(v)})
        out.append(row)
    return out


def run_group(runs: list, base: str = ".", threads: int | None = None) -> list:
    """Rows (module docstring) of ``runs`` (one experiment, one controller),
    in their order, through ``simulate_batch`` on ``threads`` threads
    (default the number of CPUs)."""
    if len({(r.experiment, r.controller, r.duration) for r in runs}) != 1:
        raise InputValueError("run_group: a group holds runs of one experiment, one controller "
                              "and one duration")
    threads = int(threads or os.cpu_count() or 1)
    with _LOCK:
        return _run_group(runs, base, threads)


def _run_group(runs, base, threads):
    try:
        return _rows(runs, _batch(runs, base, threads), base)
    except InputValueError as exc:
        if "change the structure" not in str(exc):
            raise
    rows = {}
    by_options: dict = {}
    for i, r in enumerate(runs):
        by_options.setdefault(r.options, []).append(i)
    for idx in by_options.values():
        sub = [runs[i] for i in idx]
        rows.update(zip(idx, _rows(sub, _batch(sub, base, threads), base), strict=True))
    return [rows[i] for i in range(len(runs))]
