"""Estimates judged against their information: ``estimation.json`` and its report section.

For an estimation experiment (a :class:`~prr_dyn.simulation.experiment.Setup`
whose controller estimates θ, the thesis's (m_platform, m_link, m_bracket)
(kg) under A-S or adaptive control, ch. 5, (5.7)-(5.10)), ``runs`` closed
loops differ only by their encoder-noise seed (the plant fixed, the
experiment's reference; :func:`study`). On the same runs two estimators:

* ``least_squares``: batch weighted least squares on each run's readings
  and applied forces (:func:`prr_dyn.identification.efficiency.batch_least_squares`,
  the momentum form of (2.7) over windows);
* ``online``: the A-S / adaptive estimator's θ̂ at the end of the run (5.8)-(5.10).

Each parameter's **Cramér-Rao bound** (kg) is that of the window equations
of the run's trajectory (the true q_a of run 0; the closed-loop trajectories
of the runs differ by micrometres) under the encoder-noise model of
:mod:`prr_dyn.identification.efficiency` (σ_y² = σ_g² + δ²/12 per reading,
m²): a lower bound for every unbiased estimator *of those windows*; the
full record holds at least as much information (its bound is at most this).
**Efficiency**: ``spread`` (std over the runs, kg) against ``crb``:
``ratio`` ≤ :data:`LS_RATIO` for least squares (which checks the bound's
computation too), ≤ :data:`ONLINE_RATIO` for the online estimator;
**bias**: the true θ inside ``ci95``, the 95 % Student-t interval of the
mean estimate (kg; :func:`prr_dyn.simulation.statistics.mean_ci`). With N
runs a std has a relative sampling std ≈ 1/√(2(N − 1)) (13 % at N = 30):
a ratio is known to that precision.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["FIELDS", "ESTIMATORS", "LS_RATIO", "ONLINE_RATIO", "study", "rows", "section", "write"]

#: The fields of every row of ``estimation.json``, in order.
FIELDS = ("parameter", "estimator", "trajectory", "spread", "crb", "ratio", "mean_error_percent", "ci95")
#: The two estimators of every study.
ESTIMATORS = ("least_squares", "online")
#: Largest spread / bound of an efficient batch estimate (the criterion, not a fit).
LS_RATIO = 1.2
#: Largest spread / bound of the online estimate (the criterion).
ONLINE_RATIO = 2.0


def study(setup, controller: str, runs: int, *, sensors=None, window: int | None = None) -> dict:
    """``runs`` closed loops of ``setup`` under ``controller`` (noise seeds
    0 … runs − 1), both estimators on each.

    Parameters
    ----------
    setup : Setup
        The experiment (its plant and reference).
    controller : str
        ``"as"`` or ``"adaptive"`` (an estimating law).
    runs : int
        Runs (≥ 2; the criterion asks for ≥ 30).
    sensors : SensorConfig, optional
        Encoders; default :class:`~prr_dyn.model.encoders.SensorConfig` (1.5 µm, 0.5 count).
    window : int, optional
        Half-samples per window; default :data:`~prr_dyn.identification.efficiency.DEFAULT_WINDOW`.

    Returns
    -------
    dict
        ``names``, ``true`` (p,), ``least_squares`` and ``online`` (runs, p)
        estimates, ``crb`` (p,) (set units, kg), ``noise_m`` σ_y (m),
        ``window_s`` the window (s).
    """
    from prr_dyn.identification import efficiency
    from prr_dyn.model.encoders import SensorConfig
    from prr_dyn.simulation.batch import simulate_batch
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 2:
        raise InputValueError(f"runs must be an integer >= 2, got {runs!r}")
    sensors = sensors or SensorConfig()
    window = efficiency.DEFAULT_WINDOW if window is None else window
    b = simulate_batch(setup, controller, seeds=list(range(runs)), sensors=sensors, signals=True)
    if b.estimates is None or b.results is None or b.controllers is None:
        raise InputValueError(f"controller {controller!r} does not estimate parameters")
    pset, var = b.controllers[0].pset, efficiency.reading_variance(sensors)

    def data(r, readings):
        return efficiency.momentum_regression(setup.mech, pset, readings, r.tau, r.dt, var,
                                              window=window, q_guess=r.q_full)
    ls = np.array([efficiency.batch_least_squares(data(r, r.y)) for r in b.results])
    r0 = b.results[0]
    return {"names": tuple(b.estimates["names"]), "true": np.asarray(b.estimates["true"][0], float),
            "least_squares": ls, "online": np.asarray(b.estimates["final"], float),
            "crb": efficiency.cramer_rao(data(r0, r0.q)), "noise_m": float(np.sqrt(var)),
            "window_s": window * setup.dt}


def rows(trajectory: str, result: dict) -> list[dict]:
    """The rows of ``estimation.json`` of one :func:`study` (fields :data:`FIELDS`;
    spread, crb and ci95 in kg, mean_error_percent in %)."""
    from prr_dyn.simulation.statistics import mean_ci
    out = []
    for est in ESTIMATORS:
        for i, name in enumerate(result["names"]):
            ci = mean_ci(result[est][:, i], name=f"{trajectory} {est} {name}")
            true, crb = float(result["true"][i]), float(result["crb"][i])
            out.append({"parameter": name, "estimator": est, "trajectory": trajectory, "spread": ci.std,
                        "crb": crb, "ratio": ci.std / crb, "mean_error_percent": 100 * (ci.mean - true) / true,
                        "ci95": [ci.low, ci.high], "true": true})
    return out


def _verdict(row) -> tuple[bool, bool]:
    limit = LS_RATIO if row["estimator"] == "least_squares" else ONLINE_RATIO
    return row["ratio"] <= limit, row["ci95"][0] <= row["true"] <= row["ci95"][1]


def section(doc: dict) -> list[str]:
    """The report's section on ``estimation.json``'s content (markdown lines)."""
    n = doc["runs"]
    md = ["## Estimates judged against their information (Cramér-Rao bounds)", "",
          f"{n} runs per trajectory and controller, differing only by the encoder-noise seed (plant "
          f"`{doc['plant']}`, encoders σ_y = {doc['noise_m'] * 1e6:.3g} µm per reading: 0.5-count Gaussian "
          "noise and the 1.5 µm quantization as a uniform error). Bound: √(I⁻¹)_ii of the window "
          f"equations of the momentum form of (2.7) ({doc['window_s']:g} s windows; "
          "`prr_dyn.identification.efficiency`). Criterion: spread (std over the runs) ≤ "
          f"{LS_RATIO}× the bound for batch least squares, ≤ {ONLINE_RATIO}× for the online estimate "
          f"θ̂(end) of (5.8)-(5.10); the true value in the 95 % interval of the mean. A spread over {n} "
          f"runs is known to ±{100 / np.sqrt(2 * (n - 1)):.0f} % (1σ). `estimation.json` holds the rows.",
          "", "| trajectory | estimator | parameter | bound (g) | spread (g) | ratio | efficient | "
          "mean error (%) | 95 % interval (kg) | true (kg) | unbiased |", "|---" * 11 + "|"]
    for r in doc["rows"]:
        eff, unb = _verdict(r)
        md.append(f"| {r['trajectory']} | {r['estimator']} | {r['parameter']} | {1e3 * r['crb']:.3f} | "
                  f"{1e3 * r['spread']:.3f} | {r['ratio']:.2f} | {'yes' if eff else 'no'} | "
                  f"{r['mean_error_percent']:+.4f} | [{r['ci95'][0]:.5f}, {r['ci95'][1]:.5f}] | "
                  f"{r['true']:.4f} | {'yes' if unb else 'no'} |")
    bad = [r for r in doc["rows"] if not all(_verdict(r))]
    md += ["", f"{len(doc['rows']) - len(bad)} of {len(doc['rows'])} rows meet both criteria. The bound "
           "is that of the windows: the whole record carries more information, so an estimator may "
           "beat it. Where a row does not meet a criterion, in numbers:", ""]
    sampling = 1 / np.sqrt(2 * (n - 1))
    for r in bad:
        eff, unb = _verdict(r)
        what = []
        if not eff:
            what.append(f"spread {r['ratio']:.2f}× the bound, {(r['ratio'] - 1) / sampling:.1f} sampling "
                        f"standard deviations ({100 * sampling:.0f} %) above 1")
        if not unb:
            bias = r["mean_error_percent"] / 100 * r["true"]
            what.append(f"mean off by {1e3 * bias:+.3f} g = {bias / r['crb']:+.2f} bounds, beyond the interval's "
                        f"half-width {1e3 * (r['ci95'][1] - r['ci95'][0]) / 2:.3f} g")
        md.append(f"- {r['trajectory']}, {r['estimator']}, {r['parameter']}: " + "; ".join(what) + ".")
    md += ["", "Causes (docs/excitation.md, \"Bounds from the encoder noise, measured\"): the regressor "
           "built from the same noisy readings as the feedback's force (errors in variables), the "
           "terms the window equations leave out, and for the online estimate the forgetting "
           "(λ₀ = 10 /s: θ̂(end) weights the last ~0.1 s)."]
    return md + [""]


def write(out: Path, studies: dict, *, plant: str) -> tuple[list, dict]:
    """Write ``estimation.json`` into ``out`` from ``studies`` ({trajectory
    label: :func:`study` result}) and return the report section and the document."""
    if not studies:
        raise InputValueError("no estimation study to write")
    first = next(iter(studies.values()))
    all_rows = [r for label, res in studies.items() for r in rows(label, res)]
    doc = {"runs": int(len(first["online"])), "plant": plant, "noise_m": first["noise_m"],
           "window_s": first["window_s"], "rows": all_rows}
    Path(out).mkdir(parents=True, exist_ok=True)
    (Path(out) / "estimation.json").write_text(json.dumps(
        [{k: r[k] for k in FIELDS} for r in all_rows], indent=2, default=float))
    return section(doc), doc
