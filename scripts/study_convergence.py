"""Convergence of the A-S estimates with drive friction in θ (docs/identification.md).

    python scripts/study_convergence.py [--json] [--duration S] [--only a|b|c] [--runs N]

A-S (the thesis's three masses, each at its body's centre of mass with the
rotational inertia known (``thesis_set(mech, "known")``), and (b, F_c, F_s)
per slider, 12 parameters) with the default encoders, on

(a) the ``lab`` plant without geometric errors (friction, the ±2 % carried
    mass, the one-sample delay and the drive lag, which the prediction is
    told, ``delay=1, drive_lag=T_a``; A-S with the gains tuned on the plant
    it runs on, :func:`~prr_dyn.simulation.plants.tuned_options`),
    12 s of the designed exciting trajectory
    (:func:`prr_dyn.identification.excitation.exciting_reference`) against
    the hand-made multi-sine (:func:`prr_dyn.thesis.reproduce.excitation_reference`),
    over ``--runs`` plant variations (variation v with encoder seed v, one
    batch: :func:`~prr_dyn.simulation.batch.simulate_batch`): per parameter
    the final error (%) and the time after which it stays within 5 % of the
    plant's value (s), mean ± 95 % CI (:func:`~prr_dyn.simulation.statistics.mean_ci`),
    the runs that end outside the band counted; single runs of variation
    0: the thesis's scaled-inertia masses (``thesis_set(mech)``: the
    carried-mass draw, a point mass at the platform's centre of mass, is not
    in that set), and the delay not told; the designed batch again with
    exact encoders (what the encoder noise costs);
(b) the same with the lab profile's geometric calibration errors (each
    variation's own draw), which the controller does not know: the bias;
(c) ch5-quad, single runs: the ideal plant with the thesis's θ, with all
    three friction terms, with the terms the mechanism declares
    (``friction_set(mech, terms="declared")``: viscous only); the lab plant
    with all three, told of the delay or not: every estimate's largest
    deviation, samples with the projection active.

The friction basis's v_s and ε are declared, not estimated: the controller
gets the plant's (θ̂(0) of the coefficients: the URDF's declared friction,
b = 8.29 N s/m, F_c = F_s = 0). Relative errors are against the plant's θ
(:meth:`~prr_dyn.control.adaptive.AdaptiveSynchronized.theta_true`); a
parameter whose plant value is 0 is reported in its unit (``*_abs``).
Each run is a few seconds on the compiled loop.
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

import prr_dyn
from prr_dyn.identification import excitation
from prr_dyn.identification.friction import friction_set
from prr_dyn.identification.parameters import thesis_set
from prr_dyn.model.friction import DriveFriction
from prr_dyn.simulation.batch import ESTIMATE_BAND, estimate_summary, simulate_batch
from prr_dyn.simulation.experiment import Experiment, Setup
from prr_dyn.simulation.plants import plant_profile, tuned_options
from prr_dyn.simulation.runner import simulate
from prr_dyn.simulation.simulator import PlantConfig, SensorConfig
from prr_dyn.simulation.statistics import mean_ci
from prr_dyn.thesis import experiments, reproduce
from prr_dyn.thesis.experiments import THETA0

#: the band of the convergence time (relative error, %)
BAND = 100 * ESTIMATE_BAND


def _setup(mech, ref, name):
    exp = Experiment(name, f"{name} (estimator study, not a thesis preset)", "5.3",
                     np.array([ref.x[0], ref.x[-1]]), 0.0, 0.0, duration=float(ref.t[-1]),
                     **experiments.prr_controllers())
    return Setup(mech, exp, False, ref, PlantConfig.default(mech), 1e-3)


def lab_plant(setup, geometry: bool, variation: int = 0):
    """The lab plant of ``variation``, with its geometric calibration errors if ``geometry``."""
    plant = plant_profile(setup, "lab", variation)
    return plant if geometry else replace(plant, geometry=None)


def controller_options(mech, plant, friction: bool, told: bool = True, inertia: str = "known",
                       terms=None) -> dict:
    """A-S with (b, F_c, F_s) per slider (``terms``: which of them,
    :func:`~prr_dyn.identification.friction.friction_set`) on the plant's
    v_s, ε (declared), or the thesis's θ; the masses with their rotational
    inertia ``inertia`` (:func:`~prr_dyn.identification.parameters.mass_set`);
    the prediction told the plant's delay and drive lag (``told``) or not."""
    delay = {"delay": int(plant.delay), "drive_lag": plant.drive_lag} if told else {}
    if not friction:
        return delay
    fr, d = plant.friction, mech.drive_friction
    basis = DriveFriction.make(mech.n, viscous=d.viscous, coulomb=d.coulomb, static=d.static,
                               stribeck_velocity=fr.stribeck_velocity, smoothing=fr.smoothing)
    pset = thesis_set(mech, inertia) + friction_set(mech, friction=basis, terms=terms)
    theta0 = np.concatenate([np.asarray(THETA0), pset.nominal[len(THETA0):]])
    return {"parameter_set": pset, "theta0": theta0, **delay}


def analyse(run) -> dict:
    """Per parameter of one run: plant value, final estimate, final error,
    time to stay within BAND, max deviation (% or, plant value 0, abs)."""
    ctrl = run.controller
    h = ctrl.history
    th = h["theta_hat"]
    true = ctrl.theta_true(run.setup.plant.pi, run.setup.plant.friction)
    est = estimate_summary(h["t"], th, true, h["projection_active"])
    out = {}
    for i, name in enumerate(h["names"]):
        v = true[i]
        dev = th[:, i] - v if v == 0 else 100 * (th[:, i] - v) / v
        worst = float(dev[np.argmax(np.abs(dev))])
        if v == 0:
            out[name] = {"true": 0.0, "final": float(th[-1, i]), "final_abs": float(dev[-1]),
                         "max_abs": worst}
            continue
        tc = float(est["within_band_s"][i])
        out[name] = {"true": float(v), "final": float(th[-1, i]),
                     "final_error_percent": float(est["error_percent"][i]),
                     "time_within_5_percent_s": None if np.isinf(tc) else tc,
                     "max_deviation_percent": worst}
    return {"parameters": out, "projection_active_samples": est["projection_active_samples"],
            "max_joint_error_mm": run.metrics["max_joint_error_mm"],
            "samples": int(len(h["t"]))}


def _run(setup, plant, friction=True, told=True, profile="lab", **options):
    """One A-S run on ``plant`` with the gains tuned on its ``profile`` (:func:`tuned_options`)."""
    setup = replace(setup, plant=plant)
    t0 = time.perf_counter()
    run = simulate(setup.experiment, "as", setup=setup, controller_options=tuned_options(
        profile, "as", controller_options(setup.mech, plant, friction, told, **options), setup.experiment))
    out = analyse(run)
    out["wall_s"] = time.perf_counter() - t0
    return out


def _interval(values) -> dict | None:
    """mean ± 95 % CI of finite ``values`` (None if fewer than 2)."""
    v = np.asarray(values, float)
    return mean_ci(v).as_dict() if v.size >= 2 else None


def batch_study(setup, geometry: bool, runs: int, sensors=None, **estimator) -> dict:
    """``runs`` lab variations (variation v, encoder seed v) in one batch: per
    parameter the final error (% or abs) and the 5 % time over the runs
    (``sensors``: a SensorConfig, default the default encoders;
    ``estimator``: further A-S options, e.g. ``lambda0``)."""
    plants = [lab_plant(setup, geometry, v) for v in range(runs)]
    opts = tuned_options("lab", "as", {**controller_options(setup.mech, plants[0], True), **estimator},
                         setup.experiment)
    t0 = time.perf_counter()
    b = simulate_batch(setup, "as", seeds=list(range(runs)), plants=plants, controller_options=opts,
                       sensors=sensors)
    est = b.estimates
    out = {}
    for i, name in enumerate(est["names"]):
        if np.all(est["true"][:, i] == 0):
            out[name] = {"final_abs": _interval(est["final_abs"][:, i])}
            continue
        tc = est["within_band_s"][:, i]
        out[name] = {"final_error_percent": _interval(est["error_percent"][:, i]),
                     "max_abs_final_error_percent": float(np.abs(est["error_percent"][:, i]).max()),
                     "time_within_5_percent_s": _interval(tc[np.isfinite(tc)]),
                     "runs_outside_at_end": int(np.count_nonzero(np.isinf(tc)))}
    return {"parameters": out, "runs": runs, "wall_s": time.perf_counter() - t0,
            "projection_active_samples_max": int(est["projection_active_samples"].max()),
            "max_joint_error_mm": _interval(b.metrics["max_joint_error_mm"])}


def study(duration: float = 12.0, only=None, runs: int = 10) -> dict:
    mech = prr_dyn.load("prr")
    ik = experiments.prr_inverse_kinematics(mech)
    res = {}
    if only in (None, "a", "b"):
        periods = int(round(duration))
        trajs = {"designed": _setup(mech, excitation.exciting_reference(mech, periods=periods, ik=ik),
                                    "designed"),
                 "multi-sine": _setup(mech, reproduce.excitation_reference(mech, duration), "multi-sine")}
        for key, geometry in (("a", False), ("b", True)):
            if only not in (None, key):
                continue
            res[key] = {f"{name}, {runs} variations": batch_study(st, geometry, runs)
                        for name, st in trajs.items()}
            if key == "a":
                res[key][f"designed, {runs} variations, exact encoders"] = batch_study(
                    trajs["designed"], False, runs, SensorConfig.exact())
                for name, st in trajs.items():
                    res[key][f"{name}, variation 0, scaled-inertia masses"] = _run(
                        st, lab_plant(st, False), inertia="scaled")
                des = trajs["designed"]
                res[key]["designed, variation 0, delay not told"] = _run(des, lab_plant(des, False),
                                                                         told=False)
    if only in (None, "c"):
        st = experiments.setup("ch5-quad", mech=mech)
        lab = plant_profile(st, "lab", 0)
        res["c"] = {"ideal, thesis θ": _run(st, st.plant, friction=False, profile="ideal"),
                    "ideal, (b, F_c, F_s) in θ": _run(st, st.plant, profile="ideal"),
                    "ideal, declared friction (b) in θ": _run(st, st.plant, profile="ideal",
                                                              terms="declared"),
                    "lab, (b, F_c, F_s) in θ": _run(st, lab),
                    "lab, (b, F_c, F_s) in θ, delay not told": _run(st, lab, told=False)}
    return res


def _ci(iv, fmt="{:+.2f}") -> str:
    """"mean ± half-width" of an interval (``fmt`` for both, the half-width unsigned)."""
    if iv is None:
        return "-"
    return f"{fmt.format(iv['mean'])} ± {fmt.replace('+', '').format(0.5 * (iv['ci95'][1] - iv['ci95'][0]))}"


def _print(res):
    titles = {"a": "(a) lab plant, no geometric errors", "b": "(b) lab plant with calibration errors",
              "c": "(c) ch5-quad"}
    for key, cases in res.items():
        print(titles[key])
        for name, r in cases.items():
            if "runs" in r:
                print(f"  {name}: max joint error {_ci(r['max_joint_error_mm'], '{:.4f}')} mm, "
                      f"projection active on at most {r['projection_active_samples_max']} samples "
                      f"of a run, {r['wall_s']:.1f} s wall")
                for p, v in r["parameters"].items():
                    if "final_abs" in v:
                        print(f"    {p:12s} final {_ci(v['final_abs'], '{:+.4f}')} (abs)")
                        continue
                    print(f"    {p:12s} final error {_ci(v['final_error_percent']):>16s} % "
                          f"(max |.| {v['max_abs_final_error_percent']:.2f} %)  within 5 % from "
                          f"{_ci(v['time_within_5_percent_s'], '{:.2f}'):>13s} s, outside at the end: "
                          f"{v['runs_outside_at_end']}")
                continue
            print(f"  {name}: projection active on {r['projection_active_samples']} of "
                  f"{r['samples']} samples, max joint error {r['max_joint_error_mm']:.4f} mm, "
                  f"{r['wall_s']:.1f} s wall")
            for p, v in r["parameters"].items():
                if "final_error_percent" in v:
                    tc = v["time_within_5_percent_s"]
                    print(f"    {p:12s} plant {v['true']:9.4f}  final {v['final']:9.4f} "
                          f"({v['final_error_percent']:+7.2f} %)  within 5 % from "
                          f"{'never' if tc is None else f'{tc:.2f} s':>8s}  max dev "
                          f"{v['max_deviation_percent']:+8.1f} %")
                else:
                    print(f"    {p:12s} plant    0       final {v['final']:9.4f} (abs)  max dev "
                          f"{v['max_abs']:+.4f} (abs)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    ap.add_argument("--duration", type=float, default=12.0,
                    help="length of the exciting runs (s; whole periods of the designed one)")
    ap.add_argument("--only", choices=("a", "b", "c"), help="one part of the study")
    ap.add_argument("--runs", type=int, default=10,
                    help="plant variations (and encoder seeds) of (a) and (b), >= 2")
    a = ap.parse_args(argv)
    if a.runs < 2:
        ap.error("--runs must be >= 2 (a confidence interval needs a spread)")
    res = study(a.duration, a.only, a.runs)
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        _print(res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
