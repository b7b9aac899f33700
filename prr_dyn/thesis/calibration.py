"""The lab plant judged against the thesis's tables: rows, row classes, ``calibration.json``.

The ``lab`` plant's parameters (:data:`prr_dyn.simulation.plants.LAB_PARAMETERS`)
are identified on the rows of the thesis's ch. 4 tables (:data:`FIT_TABLES`:
Tables 4.2 and 4.3, PID and synchronized) by ``scripts/identify_lab.py``
and validated on the tables the fit did not see (:data:`VALIDATION_TABLES`:
Tables 5.2, 5.4, 5.5 and 5.6, A-S, adaptive and PID). Table 6.1 holds
specifications, not measurements: it stays a design check (ch. 6).

A *row* is one printed entry of a table: one controller's maximum absolute
error of one coordinate (x, y in mm, φ in deg, or a slider q_i in mm); its
relative error is (sim − thesis)/thesis, a fraction, with sim the mean
over the runs. A *row class* is one controller's rows of one kind
(:func:`row_kind`: joint, position or orientation errors) in one table.
The validation meets its targets when the median of |relative error| over
all its rows is ≤ :data:`MEDIAN_TARGET` and no row class has a median above
:data:`CLASS_TARGET` (:func:`summary`).
"""
from __future__ import annotations

from statistics import median

import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.thesis.experiments import THESIS_TABLES

__all__ = ["FIT_TABLES", "VALIDATION_TABLES", "MEDIAN_TARGET", "CLASS_TARGET", "KINDS", "row_kind",
           "sim_metric", "row_specs", "rows", "summary", "document", "section", "summary_line", "log_residuals"]

#: (preset, payload) of the tables the lab plant is fitted on: Tables 4.2, 4.3.
FIT_TABLES = (("ch4-line", False), ("ch4-quad", False))
#: (preset, payload) of the tables it is validated on: Tables 5.2, 5.4, 5.5, 5.6.
VALIDATION_TABLES = (("ch5-line", False), ("ch5-quad", False), ("ch5-line", True), ("ch5-quad", True))
#: Target of the validation's median |relative error| (fraction).
MEDIAN_TARGET = 0.25
#: Target of every row class's median |relative error| (fraction).
CLASS_TARGET = 0.50
#: Row kinds: metric-name stem → kind.
KINDS = {"max_abs_error_x": "position", "max_abs_error_y": "position", "max_abs_error_rz": "orientation",
         "max_abs_error_q": "joint"}


def row_kind(metric: str) -> str:
    """The kind of a table row from its metric name (``max_abs_error_x_mm``
    → ``position``, ``max_abs_error_rz_deg`` → ``orientation``,
    ``max_abs_error_q2_mm`` → ``joint``); an unknown name is an
    :class:`~prr_dyn.errors.InputValueError`."""
    for stem, kind in KINDS.items():
        if metric.startswith(stem):
            return kind
    raise InputValueError(f"not a row of the thesis's tables: {metric!r}")


def sim_metric(metric: str) -> str:
    """The simulated metric a thesis row is compared with: the joint rows
    their own; the pose rows (x, y, φ) the pose error as the encoders
    measure it (``max_abs_measured_error_*``, :func:`prr_dyn.simulation.metrics.measured_pose_errors`):
    the thesis's P-R-R measured only its sliders (§4.2, its encoders on the
    motors), so its pose errors are the forward kinematics of the measured
    joints on the nominal geometry, blind to the calibration errors."""
    kind = row_kind(metric)
    return metric if kind == "joint" else metric.replace("max_abs_error_", "max_abs_measured_error_", 1)


def row_specs(tables) -> list:
    """(preset, payload, table label, controller, metric, thesis value) of
    every printed row of ``tables`` ((preset, payload) pairs of
    :data:`~prr_dyn.thesis.experiments.THESIS_TABLES`), in print order."""
    out = []
    for key in tables:
        if key not in THESIS_TABLES:
            raise InputValueError(f"no thesis table for {key!r}")
        label, cols = THESIS_TABLES[key]
        for c, row in cols.items():
            out += [(key[0], key[1], label, c, m, float(v)) for m, v in row.items()]
    return out


def rows(tables, interval) -> list:
    """The rows of ``tables`` with their simulated means.

    Parameters
    ----------
    tables : sequence of (str, bool)
        (preset, payload) of thesis tables (e.g. :data:`VALIDATION_TABLES`).
    interval : callable
        ``interval(preset, payload, controller, metric)`` → the
        :class:`~prr_dyn.simulation.statistics.Interval` of the metric over
        the runs (mm or deg, as the metric's name says); ``metric`` is
        the row's :func:`sim_metric`.

    Returns
    -------
    list of dict
        ``table``, ``row`` (the thesis's row as a metric name, with its
        unit), ``sim_metric`` (what it is compared with), ``kind``,
        ``experiment``, ``payload``, ``controller``, ``sim_mean``, ``ci95``
        ([low, high] of the mean), ``runs``, ``thesis`` and
        ``relative_error`` ((sim − thesis)/thesis, a fraction).
    """
    out = []
    for name, payload, label, c, metric, th in row_specs(tables):
        iv = interval(name, payload, c, sim_metric(metric))
        out.append({"table": label, "row": metric, "sim_metric": sim_metric(metric),
                    "kind": row_kind(metric), "experiment": name,
                    "payload": payload, "controller": c, "sim_mean": iv.mean, "ci95": [iv.low, iv.high],
                    "runs": iv.runs, "thesis": th, "relative_error": iv.mean / th - 1.0})
    return out


def _stats(errs) -> dict:
    a = [abs(e) for e in errs]
    return {"median": float(median(a)), "worst": float(max(a)), "rows": len(a)}


def summary(table_rows) -> dict:
    """Median and worst |relative error| (fractions) of ``table_rows``
    (:func:`rows`): ``all``, ``per_table``, ``per_controller``, ``classes``
    (one entry per row class: ``table``, ``controller``, ``kind``,
    ``median``, ``worst``, ``rows``), ``worst_class``, and ``targets_met``
    (:data:`MEDIAN_TARGET` on all rows, :data:`CLASS_TARGET` on every class)."""
    if not table_rows:
        raise InputValueError("no rows to summarize")
    by_table, by_ctrl, by_class = {}, {}, {}
    for r in table_rows:
        by_table.setdefault(r["table"], []).append(r["relative_error"])
        by_ctrl.setdefault(r["controller"], []).append(r["relative_error"])
        by_class.setdefault((r["table"], r["controller"], r["kind"]), []).append(r["relative_error"])
    classes = [{"table": t, "controller": c, "kind": k, **_stats(v)} for (t, c, k), v in by_class.items()]
    everything = _stats([r["relative_error"] for r in table_rows])
    worst = max(classes, key=lambda x: x["median"])
    return {"all": everything, "per_table": {k: _stats(v) for k, v in by_table.items()},
            "per_controller": {k: _stats(v) for k, v in by_ctrl.items()}, "classes": classes,
            "worst_class": worst,
            "targets_met": everything["median"] <= MEDIAN_TARGET and worst["median"] <= CLASS_TARGET}


def document(fit_rows, validation_rows, fit) -> dict:
    """The content of ``calibration.json``: ``fit`` and ``validation`` (row
    lists of :func:`rows`), ``parameters`` (the stored identification's,
    name → ``value``, ``ci95``, ``unit``, ``bounds``; the delay, a choice,
    with its ``choices``), their ``summary``
    (:func:`summary`), the ``targets`` and the ``command`` that made the fit."""
    from prr_dyn.simulation.plants import LAB_PARAMETERS
    params = {k: {**fit["parameters"][k], "bounds": list(LAB_PARAMETERS[k][0]),
                  "description": LAB_PARAMETERS[k][2]} for k in LAB_PARAMETERS}
    params["delay"] = {**fit["delay"], "description": "samples of computation delay (a choice, not an interval)"}
    return {"fit": fit_rows, "validation": validation_rows, "parameters": params,
            "fit_summary": summary(fit_rows), "validation_summary": summary(validation_rows),
            "targets": {"median": MEDIAN_TARGET, "row_class_median": CLASS_TARGET},
            "gains": fit.get("gains"), "command": fit.get("command")}


def _pct(x: float) -> str:
    return f"{100 * x:+.0f} %"


def _value(name: str, p: dict) -> str:
    if "choices" in p:
        return f"`{name}` = {p['value']} {p['unit']} (of {p['choices']})"
    scale, unit = (1e3, "ms") if p["unit"] == "s" else (1.0, "")
    ci = p.get("ci95")
    ci_text = f" [{scale * ci[0]:.3g}, {scale * ci[1]:.3g}]" if ci else " (no interval)"
    return f"`{name}` = {scale * p['value']:.3g}{' ' + unit if unit else ''}{ci_text}"


def section(doc: dict, runs: int) -> list:
    """The report's calibration section (markdown lines) from
    :func:`document`'s ``doc``; ``runs``: runs per row."""
    val, fit = doc["validation_summary"], doc["fit_summary"]
    md = ["## Calibration of the `lab` plant: identified on ch. 4, validated on ch. 5", "",
          f"The `lab` plant's parameters were fitted by least squares on the {fit['all']['rows']} rows of "
          "Tables 4.2 and 4.3 (PID and synchronized) and are judged here on the "
          f"{val['all']['rows']} rows of Tables 5.2, 5.4, 5.5 and 5.6 (A-S, adaptive, PID), which the fit "
          f"did not see (`calibration.json`; fit: `{doc['command']}`). Fitted values, 95 % intervals "
          "(linearized, from the fit's Jacobian and residual spread): "
          + "; ".join(_value(k, p) for k, p in doc["parameters"].items()) + " (a parameter whose "
          "interval spans its whole range is not determined by the fit's rows). The pose rows are "
          "compared with the pose error as the joint encoders measure it (`sim_metric` "
          "`max_abs_measured_error_*`: the thesis measured only its sliders, §4.2), the joint rows "
          "with the joint errors.", "",
          f"Relative error (sim − thesis)/thesis of the mean over {runs} runs per row. Fit: median "
          f"|error| {100 * fit['all']['median']:.0f} %, worst {100 * fit['all']['worst']:.0f} %. "
          f"**Validation: median {100 * val['all']['median']:.0f} %** (target ≤ "
          f"{100 * MEDIAN_TARGET:.0f} %), worst {100 * val['all']['worst']:.0f} %; worst row class "
          f"{val['worst_class']['table']} `{val['worst_class']['controller']}` "
          f"{val['worst_class']['kind']} errors, median {100 * val['worst_class']['median']:.0f} % "
          f"(target ≤ {100 * CLASS_TARGET:.0f} % for every class): targets "
          f"**{'met' if val['targets_met'] else 'not met'}**.", "",
          "| table | controller | joint (median, worst) | position | orientation |", "|---|---|---|---|---|"]
    cls = {(c["table"], c["controller"], c["kind"]): c for c in val["classes"]}
    for t, c in dict.fromkeys((r["table"], r["controller"]) for r in doc["validation"]):
        cells = [f"{100 * cls[(t, c, k)]['median']:.0f} %, {100 * cls[(t, c, k)]['worst']:.0f} %"
                 if (t, c, k) in cls else "–" for k in ("joint", "position", "orientation")]
        md.append(f"| {t} | `{c}` | " + " | ".join(cells) + " |")
    md += ["", "Per table (median, worst |error|): " + "; ".join(
        f"{t} {100 * s['median']:.0f} %, {100 * s['worst']:.0f} %" for t, s in val["per_table"].items())
        + ". Per controller: " + "; ".join(
        f"`{c}` {100 * s['median']:.0f} %, {100 * s['worst']:.0f} %" for c, s in val["per_controller"].items())
        + ".", "", "| table | controller | row | sim (mean [95 % CI]) | thesis | relative error |",
        "|---|---|---|---|---|---|"]
    for r in doc["fit"] + doc["validation"]:
        md.append(f"| {r['table']} | `{r['controller']}` | {r['row']} | {r['sim_mean']:.4f} "
                  f"[{r['ci95'][0]:.4f}, {r['ci95'][1]:.4f}] | {r['thesis']:.4f} | "
                  f"{_pct(r['relative_error'])} |")
    return md + [""]


def log_residuals(table_rows) -> np.ndarray:
    """ln(sim/thesis) of every row: the fit's residuals (a relative
    misfit, the same for an error too large or too small by a factor)."""
    sim = np.array([r["sim_mean"] for r in table_rows], float)
    th = np.array([r["thesis"] for r in table_rows], float)
    if np.any(sim <= 0) or not np.all(np.isfinite(sim)):
        raise InputValueError("a simulated error is not a positive finite number")
    return np.log(sim / th)


def summary_line(doc: dict, link: str) -> list:
    """The report summary's lines on the calibration (markdown), from
    :func:`document`'s ``doc``; ``link``: the section's anchor."""
    val = doc["validation_summary"]
    w = val["worst_class"]
    return [f"**Calibration of the `lab` plant** ([section]({link}), `calibration.json`): fitted on "
            f"Tables 4.2-4.3, validated on Tables 5.2-5.6: median |relative error| "
            f"{100 * val['all']['median']:.0f} % (target ≤ {100 * MEDIAN_TARGET:.0f} %), worst row class "
            f"{w['table']} `{w['controller']}` {w['kind']} {100 * w['median']:.0f} % (target ≤ "
            f"{100 * CLASS_TARGET:.0f} %): **{'met' if val['targets_met'] else 'not met'}**.", ""]
