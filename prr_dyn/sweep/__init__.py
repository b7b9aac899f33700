"""``prr-dyn sweep SPEC.yaml --out DIR [--scheduler ADDRESS] [--json]``: many runs on Dask.

A sweep is a grid or a random draw over experiments, controllers, gains,
payloads, plant profiles and variations, and replicates (docs/sweeps.md):

* :mod:`prr_dyn.sweep.spec`: the YAML specification, checked field by field;
* :mod:`prr_dyn.sweep.keys`: the runs, their keys, and the noise seeds and
  plant variations derived from the keys (never from the order of execution);
* :mod:`prr_dyn.sweep.execute`: a group of runs → one ``simulate_batch`` call;
* :mod:`prr_dyn.sweep.runner`: the groups on Dask (a local cluster by
  default, a real one with ``--scheduler``);
* :mod:`prr_dyn.sweep.output`: the table (CSV, Parquet), intervals, plots.

:func:`run_sweep` does all of it and returns the summary ``--json`` prints.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from distributed import Client

    from prr_dyn.sweep.keys import RunSpec
    from prr_dyn.sweep.spec import Spec

__all__ = ["run_sweep", "add_subparser"]


def run_sweep(spec: Spec | str | Path, out: str | Path, *, scheduler: str | None = None,
              client: Client | None = None, progress: bool = True, figures: bool = True) -> dict:
    """Run a sweep and write its table, intervals and figures.

    The entry point of ``prr-dyn sweep`` (docs/sweeps.md).

    Parameters
    ----------
    spec : Spec or str or Path
        A :class:`~prr_dyn.sweep.spec.Spec` or the path of a spec file (YAML).
    out : str or Path
        Output directory (results table, ``summary.json``, figures).
    scheduler : str, optional
        Address of a running Dask scheduler ("tcp://host:port"), or
        ``"synchronous"`` (no Dask); default a local cluster in this process
        (:func:`prr_dyn.sweep.runner.execute`).
    client : distributed.Client, optional
        An existing Dask client to run on.
    progress : bool, optional
        A progress bar on stderr.
    figures : bool, optional
        Write the interval figures.

    Returns
    -------
    dict
        ``runs`` (number), ``results`` (the CSV's path), ``parquet``,
        ``figures`` (paths), ``intervals``
        (:func:`prr_dyn.sweep.output.intervals`), ``wall_s`` (s); also
        written as ``summary.json``.

    Raises
    ------
    SweepSpecError
        The spec file is missing or malformed, a field has a wrong value, an
        experiment, payload or plant does not set up, or a metric is unknown.
    SchedulerUnreachable
        The scheduler cannot be reached within the connect timeout.
    """
    from prr_dyn.errors import SweepSpecError
    from prr_dyn.sweep import keys, output, runner
    from prr_dyn.sweep import spec as specs
    sp = spec if isinstance(spec, specs.Spec) else specs.load(spec)
    out = Path(out)
    runs = keys.expand(sp)
    _check_inputs(sp, runs)

    def chosen(rows: list[dict]) -> tuple[str, ...]:
        if sp.metrics is not None:
            return tuple(sp.metrics)
        return tuple(k for k in rows[0] if k.startswith("max_joint_error_"))

    def check(rows: list[dict]) -> None:
        missing = [m for m in chosen(rows) if m not in rows[0]]
        if missing:
            known = [k for k, v in rows[0].items() if isinstance(v, float)]
            raise SweepSpecError(f"sweep spec {sp.source}: field 'metrics': the runs have no "
                                 f"{', '.join(map(repr, missing))} (they have: {', '.join(known)})")

    t0 = time.perf_counter()
    rows = runner.execute(runs, base=str(sp.base), scheduler=scheduler, client=client,
                          progress=progress, check=check)
    wall = time.perf_counter() - t0
    paths = output.write_table(rows, out)
    metrics = chosen(rows)
    summary = output.intervals(rows, metrics)
    figs = output.write_figures(summary, metrics, out) if figures else []
    res = {"runs": len(rows), "results": str(paths["csv"]), "parquet": str(paths["parquet"]),
           "figures": [str(f) for f in figs], "intervals": summary, "wall_s": wall}
    (out / "summary.json").write_text(json.dumps(res, indent=2))
    return res


def _check_inputs(sp: Spec, runs: list[RunSpec]) -> None:
    """Every (experiment, payload) sets up and every (plant, variation) is
    accepted here, before any task is sent: bad input fails at once, naming
    the field (the compiled libraries are not needed for this)."""
    from prr_dyn.errors import PrrDynError, SweepSpecError
    from prr_dyn.simulation.plants import plant_profile
    from prr_dyn.sweep.execute import setup_of
    for r in {(r.experiment, r.payload, r.plant, r.plant_variation, r.duration): r
              for r in runs}.values():
        try:
            st = setup_of(r.experiment, r.payload, str(sp.base), r.duration)
        except PrrDynError as exc:
            field = "payloads" if r.payload and "payload" in str(exc) else "experiments"
            raise SweepSpecError(f"sweep spec {sp.source}: field '{field}': {exc}") from None
        try:
            plant_profile(st, r.plant, r.plant_variation)
        except PrrDynError as exc:
            raise SweepSpecError(f"sweep spec {sp.source}: field 'plants': {exc}") from None


def _cli(args: argparse.Namespace) -> int:
    # progress goes to stderr: --json keeps stdout clean
    res = run_sweep(args.spec, args.out, scheduler=args.scheduler, progress=True)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"{res['runs']} runs in {res['wall_s']:.1f} s: {res['results']}, {res['parquet']}, "
              f"{len(res['figures'])} figures")
    return 0


def add_subparser(sub: Any) -> None:
    """Register ``prr-dyn sweep``."""
    p = sub.add_parser("sweep", help="run a grid or random draw of experiments on Dask")
    p.add_argument("spec", help="sweep specification (YAML, docs/sweeps.md)")
    p.add_argument("--out", required=True, help="output directory (table, plots, summary.json)")
    p.add_argument("--scheduler", default=None,
                   help="address of a running Dask scheduler (tcp://host:port); default a local "
                   "cluster in this process; 'synchronous': no Dask")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (runs, results, ...)")
    p.set_defaults(func=_cli)
