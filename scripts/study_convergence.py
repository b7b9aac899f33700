"""Convergence of the A-S estimates with drive friction in θ (docs/identification.md).

    python scripts/study_convergence.py [--json] [--duration S] [--only a|b|c]

A-S (``friction="per_joint"``: the thesis's three masses and (b, F_c, F_s)
per slider, 12 parameters) with the default encoders, on

(a) the ``lab`` plant without geometric errors (variation 0: friction,
    the ±2 % carried mass, the one-sample delay and the drive lag, which
    the prediction is told, ``delay=1, drive_lag=T_a``; one run not told), 12 s of the designed exciting
    trajectory (:func:`prr_dyn.identification.excitation.exciting_reference`)
    against the hand-made multi-sine (:func:`prr_dyn.thesis.reproduce.excitation_reference`):
    per parameter the final error (%), the time after which it stays within
    5 % of the plant's value (s; None if it does not), the largest deviation;
    also with the carried mass at its nominal value (the ±2 % draw is a
    point mass at the platform centre, which the one-parameter platform of
    the thesis's set cannot represent: the estimate absorbs it in m_link);
(b) the same plant with the P-R-R's calibration errors
    (:func:`prr_dyn.thesis.prr.calibration_errors`, seeded draw 0), which
    the controller does not know: the bias (final error);
(c) ch5-quad on the ``ideal`` plant (friction in θ and not) and on ``lab``:
    every estimate's largest deviation, samples with the projection active.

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
from prr_dyn.control.adaptive import THETA0
from prr_dyn.identification import excitation
from prr_dyn.identification.friction import friction_set
from prr_dyn.identification.parameters import thesis_set
from prr_dyn.model.friction import DriveFriction
from prr_dyn.simulation.experiment import Experiment, Setup
from prr_dyn.simulation.plants import plant_profile, tuned_options, variation_rng
from prr_dyn.simulation.runner import simulate
from prr_dyn.simulation.simulator import PlantConfig
from prr_dyn.thesis import experiments, prr, reproduce

#: the band of the convergence time (relative error, %)
BAND = 5.0


def _setup(mech, ref, name):
    exp = Experiment(name, f"{name} (estimator study, not a thesis preset)", "5.3",
                     np.array([ref.x[0], ref.x[-1]]), 0.0, 0.0, duration=float(ref.t[-1]))
    return Setup(mech, exp, False, ref, PlantConfig.default(mech), 1e-3)


def lab_plant(setup, geometry: bool):
    """The lab plant of variation 0, with the seeded calibration errors if ``geometry``."""
    plant = plant_profile(setup, "lab", 0)
    if geometry:
        plant = replace(plant, geometry=prr.calibration_errors(setup.mech, variation_rng("study", 0)))
    return plant


def controller_options(mech, plant, friction: bool, told: bool = True) -> dict:
    """A-S with (b, F_c, F_s) per slider on the plant's v_s, ε (declared), or
    the thesis's θ; the prediction told the plant's delay and drive lag (``told``) or not."""
    delay = {"delay": int(plant.delay), "drive_lag": plant.drive_lag} if told else {}
    if not friction:
        return delay
    fr, d = plant.friction, mech.drive_friction
    basis = DriveFriction.make(mech.n, viscous=d.viscous, coulomb=d.coulomb, static=d.static,
                               stribeck_velocity=fr.stribeck_velocity, smoothing=fr.smoothing)
    pset = thesis_set(mech) + friction_set(mech, friction=basis)
    theta0 = np.concatenate([np.asarray(THETA0), basis.coefficients.ravel()])
    return {"parameter_set": pset, "theta0": theta0, **delay}


def analyse(run) -> dict:
    """Per parameter: plant value, final estimate, final error, time to stay within BAND, max deviation."""
    ctrl = run.controller
    h = ctrl.history
    t, th = h["t"], h["theta_hat"]
    fr = run.setup.plant.friction
    true = ctrl.theta_true(run.setup.plant.pi, fr)
    out = {}
    for i, name in enumerate(h["names"]):
        v = true[i]
        if v == 0:
            dev = th[:, i] - v
            out[name] = {"true": 0.0, "final": float(th[-1, i]), "final_abs": float(dev[-1]),
                         "max_abs": float(dev[np.argmax(np.abs(dev))])}
            continue
        pct = 100 * (th[:, i] - v) / v
        outside = np.flatnonzero(np.abs(pct) > BAND)
        if len(outside) == 0:
            tc = 0.0
        elif outside[-1] == len(t) - 1:
            tc = None
        else:
            tc = float(t[outside[-1] + 1])
        out[name] = {"true": float(v), "final": float(th[-1, i]), "final_error_percent": float(pct[-1]),
                     "time_within_5_percent_s": tc, "max_deviation_percent": float(pct[np.argmax(np.abs(pct))])}
    act = h["projection_active"]
    return {"parameters": out, "projection_active_samples": int(np.count_nonzero(act)),
            "max_joint_error_mm": float(1e3 * np.abs(run.result.q - run.setup.reference.q).max()),
            "samples": int(len(t))}


def _run(setup, plant, friction=True, told=True, profile="lab"):
    """One A-S run on ``plant`` with the gains tuned on its ``profile`` (:func:`tuned_options`)."""
    setup = replace(setup, plant=plant)
    t0 = time.perf_counter()
    run = simulate(setup.experiment, "as", setup=setup, controller_options=tuned_options(
        profile, "as", controller_options(setup.mech, plant, friction, told)))
    out = analyse(run)
    out["wall_s"] = time.perf_counter() - t0
    return out


def study(duration: float = 12.0, only=None) -> dict:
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
            res[key] = {name: _run(st, lab_plant(st, geometry)) for name, st in trajs.items()}
            if key == "a":
                des = trajs["designed"]
                res[key]["designed, delay not told"] = _run(des, lab_plant(des, False), told=False)
                for name, st in trajs.items():
                    res[key][f"{name}, carried mass nominal"] = _run(
                        st, replace(lab_plant(st, False), pi=st.plant.pi))
    if only in (None, "c"):
        st = experiments.setup("ch5-quad", mech=mech)
        lab = plant_profile(st, "lab", 0)
        res["c"] = {"ideal, thesis θ": _run(st, st.plant, friction=False, profile="ideal"),
                    "ideal, friction in θ": _run(st, st.plant, profile="ideal"),
                    "lab, friction in θ": _run(st, lab),
                    "lab, friction in θ, delay not told": _run(st, lab, told=False)}
    return res


def _print(res):
    titles = {"a": "(a) lab plant, no geometric errors", "b": "(b) lab plant with calibration errors",
              "c": "(c) ch5-quad"}
    for key, cases in res.items():
        print(titles[key])
        for name, r in cases.items():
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
    a = ap.parse_args(argv)
    res = study(a.duration, a.only)
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        _print(res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
