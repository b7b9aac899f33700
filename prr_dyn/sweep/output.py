"""The outputs of a sweep: a tidy table, intervals per configuration, plots.

* ``results.csv`` and ``results.parquet``: one row per run, the key fields
  (:meth:`prr_dyn.sweep.keys.RunSpec.row`; ``payload`` true whenever a
  payload is in the plant) then the metrics, units in the names by the
  kind of joint or coordinate (mm and N prismatic/translation, deg and Nm
  revolute/rotation, :mod:`prr_dyn.simulation.metrics`); a column a run
  does not have is empty.
* :func:`intervals`: for every configuration (the key fields but the
  replicate, its variation and noise seed) and every metric of the spec,
  the mean and its 95 % Student-t interval over the replicates
  (:func:`prr_dyn.simulation.statistics.mean_ci`; one replicate: the mean
  alone, ``ci95`` null).
* ``<metric>.png``: the metric's mean and interval per controller (and gain
  set), one marker per plant profile, one panel per experiment and payload.
"""
from __future__ import annotations

import csv
import json
from pathlib import Path

__all__ = ["write_table", "intervals", "write_figures", "CONFIG_FIELDS"]

#: The fields that name a configuration (rows that differ only in the
#: replicate are repetitions of one configuration).
CONFIG_FIELDS = ("experiment", "payload", "controller", "options", "plant")


def _columns(rows) -> list:
    cols = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    return cols


def write_table(rows, out: Path) -> dict:
    """Write ``results.csv`` and ``results.parquet`` into ``out``; returns their paths."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    cols = _columns(rows)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, pq_path = out / "results.csv", out / "results.parquet"
    with csv_path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols, restval="")
        w.writeheader()
        w.writerows(rows)
    data = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        kinds = {type(v) for v in vals if v is not None}
        if kinds == {int, float}:
            vals = [None if v is None else float(v) for v in vals]
        elif len(kinds) > 1:                 # e.g. an option that is a number here, a word there
            vals = [None if v is None else json.dumps(v) for v in vals]
        data[c] = vals
    pq.write_table(pa.table(data), pq_path)
    return {"csv": csv_path, "parquet": pq_path}


def intervals(rows, metrics) -> list:
    """Mean and 95 % interval per configuration and metric (module docstring)."""
    from prr_dyn.simulation.statistics import mean_ci
    by = {}
    for r in rows:
        by.setdefault(tuple(r[k] for k in CONFIG_FIELDS), []).append(r)
    out = []
    for cfg, rs in by.items():
        for m in metrics:
            vals = [r[m] for r in rs]
            entry = dict(zip(CONFIG_FIELDS, cfg, strict=True), metric=m, runs=len(vals))
            if len(vals) >= 2:
                ci = mean_ci(vals, name=f"{m} of {dict(zip(CONFIG_FIELDS, cfg, strict=True))}")
                entry.update(mean=ci.mean, ci95=[ci.low, ci.high])
            else:
                entry.update(mean=float(vals[0]), ci95=None)
            out.append(entry)
    return out


def _label(e) -> str:
    opts = json.loads(e["options"])
    return e["controller"] + ("\n" + ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                                               for k, v in opts.items()) if opts else "")


def write_figures(summary, metrics, out: Path) -> list:
    """One ``<metric>.png`` per metric (module docstring); returns the paths."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = []
    for m in metrics:
        entries = [e for e in summary if e["metric"] == m]
        panels = list(dict.fromkeys((e["experiment"], e["payload"]) for e in entries))
        plants = list(dict.fromkeys(e["plant"] for e in entries))
        fig, axes = plt.subplots(1, len(panels), figsize=(max(6.0, 4.5 * len(panels)), 3.8), squeeze=False)
        for ax, (exp, pay) in zip(axes[0], panels, strict=True):
            es = [e for e in entries if (e["experiment"], e["payload"]) == (exp, pay)]
            labels = list(dict.fromkeys(_label(e) for e in es))
            for j, p in enumerate(plants):
                xs, ys, err = [], [], [[], []]
                for e in es:
                    if e["plant"] != p:
                        continue
                    xs.append(labels.index(_label(e)) + (j - (len(plants) - 1) / 2) * 0.15)
                    ys.append(e["mean"])
                    lo, hi = e["ci95"] or (e["mean"], e["mean"])
                    err[0].append(e["mean"] - lo)
                    err[1].append(hi - e["mean"])
                ax.errorbar(xs, ys, yerr=err, fmt="o", capsize=4, label=f"plant {p}")
            ax.set_xticks(range(len(labels)), labels, fontsize=8)
            ax.set_xlim(-0.5, len(labels) - 0.5)
            ax.set_title(f"{exp}{' + payload' if pay else ''}", fontsize=9)
            ax.set_ylabel(m)
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=8)
        fig.suptitle(f"{m}: mean and 95 % interval over the replicates", fontsize=10)
        fig.tight_layout()
        path = out / f"{m}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        files.append(path)
    return files
