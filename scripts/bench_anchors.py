"""Speed anchors: the project's plant step against MuJoCo and Pinocchio's C++.

    python scripts/bench_anchors.py [MODEL ...] [--json] [--repeat N] [--duration S]

For each mechanism (default prr, five_bar, delta, stewart), in one process,
CPU time (``time.process_time``, best of ``--repeat``) per 1 ms of
simulated time, under one open-loop input τ(t) (N | N·m), held over each
1 ms sample, for ``--duration`` s from rest at an assembled configuration:

* ``plant_step_us``: the project's compiled plant step, replayed along its
  own run (``plant_step_us`` of ``scripts/bench_loop.py``: no Python
  around the calls);
* ``mujoco_default_us``: MuJoCo on the project's MJCF export
  (:func:`prr_dyn.interop.mujoco_check.mujoco_model`) with MuJoCo's
  defaults: soft loops (solref 0.02 s, 1; solimp 0.9, 0.95, 0.001, 0.5, 2),
  Euler, its default timestep (2 ms: τ is sampled at each of its steps);
* ``mujoco_matched_us``: the same with the export's own settings (RK4 at
  0.5 ms, stiff loops: :data:`~prr_dyn.interop.mjcf.DEFAULT_SOLREF`,
  :data:`~prr_dyn.interop.mjcf.DEFAULT_SOLIMP`), the settings that match
  the project's accuracy;
* ``pinocchio_rk4_us``: one RK4 step per sample on Pinocchio's C++
  ``pin.constraintDynamics`` (the tree with the loops as
  ``RigidConstraintModel``, proximal μ = 1e-12, Baumgarte gains
  Kp = ω², Kd = 2ω with ω = ``--baumgarte``), the drives' armature, viscous
  and Coulomb friction as in the project's plant; its stages and the
  configuration update (``pin.integrate``) are Python calls, so it includes
  about 4 binding calls' overhead per stage. ``pinocchio_call_us`` is one
  ``constraintDynamics`` call alone, at the start, and
  ``pinocchio_rk4_floor_us`` four of them: what the same RK4 would cost in
  C++ without the Python between the calls (a lower bound).

MuJoCo runs through ``mujoco.rollout`` (its C loop: no Python per step).
Each anchor's ``*_gap_m`` is its largest loop gap over the timed motion,
max |Φ(q)| (m) of :func:`prr_dyn.model.closure.residual` on the
configurations it visited, the same measure for all. The inputs: the
P-R-R's and the five-bar's sine forces of ``scripts/compare_mujoco.py``
(the five-bar from its hanging equilibrium), elsewhere the drives held
against gravity at the assembled reference plus ±5 N | N·m cosines
(:func:`~prr_dyn.interop.mujoco_check.gravity_held_forces`). Ratios are
anchor / project. The machine's load average is printed with the numbers:
on a loaded machine every timing is inflated, the ratios less so.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_loop  # noqa: E402  (scripts/, for plant_step_us)
import compare_mujoco  # noqa: E402  (scripts/, for its inputs and MuJoCo's defaults)

import prr_dyn  # noqa: E402
from prr_dyn.errors import InputValueError, PrrDynError  # noqa: E402
from prr_dyn.interop import mujoco_check  # noqa: E402
from prr_dyn.model import closure  # noqa: E402
from prr_dyn.symbolic.step import friction_vector  # noqa: E402

MODELS = ("prr", "five_bar", "delta", "stewart")
DT = 1e-3     # the project's sample period (s)
ANCHORS = ("mujoco_default", "mujoco_matched", "pinocchio_rk4")


def open_loop_input(mech):
    """(forces, q_a0, q_guess) of ``mech``'s open-loop input (module docstring)."""
    forces, start = compare_mujoco.INPUTS.get(mech.name, (None, "gravity held"))
    q_a0 = q_guess = None
    if start == "hanging":
        q_a0, q_guess = compare_mujoco._hanging(mech)
    if start == "gravity held":
        forces = mujoco_check.gravity_held_forces(mech)
    return forces, q_a0, q_guess


def loop_gap(mech, Q) -> float:
    """max over the rows of ``Q`` (configurations) of max |Φ(q)| (m)."""
    data = mech.model.createData()
    return max(float(np.abs(closure.residual(mech, data, q)).max()) for q in Q)


def cpu_best(f, repeat: int) -> float:
    """Best CPU time (s) of ``repeat`` calls of ``f``."""
    return bench_loop._timed(f, repeat, time.process_time)


def project(mech, forces, q_a0, q_guess, duration, repeat):
    sim, run = mujoco_check.open_loop_run(mech, forces, duration, q_a0=q_a0, q_guess=q_guess, dt=DT)
    st = SimpleNamespace(plant=sim.plant, dt=DT)
    us = bench_loop.plant_step_us(sim, st, run, repeat)
    return sim, run, us, loop_gap(mech, run.q_full)


def mujoco_anchor(mech, run, duration, repeat, default: bool):
    """µs per 1 ms simulated and loop gap of MuJoCo on the export, from the
    project run's start, under its forces ``run.tau`` (zero-order hold)."""
    import mujoco
    from mujoco import rollout
    if default:
        o = mujoco.MjOption()
        m, d = mujoco_check.mujoco_model(mech, run.q_full[0], timestep=o.timestep,
                                         **compare_mujoco.MUJOCO_DEFAULTS)
        m.opt.integrator = o.integrator
    else:
        m, d = mujoco_check.mujoco_model(mech, run.q_full[0])
    h = m.opt.timestep
    nstep = int(round(duration / h))
    sample = np.minimum((np.arange(nstep) * h / DT + 1e-9).astype(int), len(run.tau) - 2)
    control = np.ascontiguousarray(np.asarray(run.tau)[sample][None])
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, x0, spec)
    out = {}

    def roll():
        out["state"], _ = rollout.rollout(m, d, x0[None], control)
    cpu = cpu_best(roll, repeat)
    qpos = out["state"][0, :, 1:1 + m.nq]          # [time, qpos, qvel, ...]: q (bench())
    if not np.all(np.isfinite(qpos)):
        raise RuntimeError(f"{mech.name}: MuJoCo's run diverged")
    return 1e6 * cpu * DT / (nstep * h), loop_gap(mech, qpos), h


class PinocchioRK4:
    """RK4 on the tree (q, v) with Pinocchio's ``constraintDynamics`` and
    the plant's drives (armature, friction), one step per sample ``h``."""

    def __init__(self, mech, plant, baumgarte: float, h: float = DT):
        from prr_dyn.model.build import constraint_models
        from prr_dyn.model.friction import friction_force
        from prr_dyn.symbolic.step import FRICTION_FIELDS
        self.mech, self.h = mech, h
        self.model = model = pin.Model(mech.model)
        model.armature[mech.idx_a] += plant.armature
        self.data = model.createData()
        _, self.cms = constraint_models(model, mech.loop_frames)
        for cm in self.cms:
            cm.setBaumgarteCorrectorParameters(
                pin.BaumgarteCorrectorParameters(baumgarte ** 2, 2.0 * baumgarte))
        self.cds = pin.StdVec_RigidConstraintData()
        for cm in self.cms:
            self.cds.append(cm.createData())
        pin.initConstraintDynamics(model, self.data, self.cms, self.cds)
        self.prox = pin.ProximalSettings(1e-12, 1e-12, 50)
        self.tau = np.zeros(model.nv)
        fr = plant.friction
        blocks = [np.asarray(getattr(fr, k), float) for k in FRICTION_FIELDS]
        self.friction = lambda v_a: friction_force(v_a, *blocks)

    def acceleration(self, q, v, tau_a):
        ia = self.mech.idx_a
        self.tau[ia] = tau_a - self.friction(v[ia])
        return pin.constraintDynamics(self.model, self.data, q, v, self.tau, self.cms, self.cds,
                                      self.prox)

    def step(self, q, v, tau_a):
        f, h, model = self.acceleration, self.h, self.model
        a1 = f(q, v, tau_a)
        v2 = v + 0.5 * h * a1
        a2 = f(pin.integrate(model, q, 0.5 * h * v), v2, tau_a)
        v3 = v + 0.5 * h * a2
        a3 = f(pin.integrate(model, q, 0.5 * h * v2), v3, tau_a)
        v4 = v + h * a3
        a4 = f(pin.integrate(model, q, h * v3), v4, tau_a)
        return (pin.integrate(model, q, h / 6 * (v + 2 * v2 + 2 * v3 + v4)),
                v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4))


def pinocchio_anchor(mech, sim, run, repeat, baumgarte):
    rk = PinocchioRK4(mech, sim.plant, baumgarte)
    steps = len(run.q_full) - 1
    tau = np.asarray(run.tau)
    Q = np.empty((steps + 1, rk.model.nq))
    q0, v0 = np.asarray(run.q_full[0], float), np.zeros(rk.model.nv)
    # the same mechanism: the first acceleration against the project's plant
    fd_lib = sim.res.step.plant_fd
    fd = np.array(fd_lib(q0, v0[mech.idx_a], tau[0], sim.plant.pi, sim.plant.armature,
                         friction_vector(sim.plant.friction), np.zeros(fd_lib.inputs[6].size)),
                  float).ravel()
    a0 = rk.acceleration(q0, v0, tau[0])[mech.idx_a]
    agree = float(np.abs(a0 - fd).max() / max(np.abs(fd).max(), 1e-300))
    if not agree <= 1e-8:     # both solve the same linear system: round-off, ~1e-13 and below
        raise RuntimeError(f"{mech.name}: the Pinocchio anchor's q̈_a differs from the project "
                           f"plant's by {agree:.2g} (relative): not the same mechanism")

    def go():
        q, v = q0.copy(), v0.copy()
        Q[0] = q
        for k in range(steps):
            q, v = rk.step(q, v, tau[k])
            Q[k + 1] = q
    cpu = cpu_best(go, repeat)
    if not np.all(np.isfinite(Q)):
        raise RuntimeError(f"{mech.name}: the Pinocchio RK4 run diverged")
    calls = 2000
    tau_full = np.zeros(rk.model.nv)
    tau_full[mech.idx_a] = tau[0]
    args = (rk.model, rk.data, q0, v0, tau_full, rk.cms, rk.cds, rk.prox)

    def one():
        for _ in range(calls):
            pin.constraintDynamics(*args)
    call_us = 1e6 * cpu_best(one, repeat) / calls
    return 1e6 * cpu / steps, loop_gap(mech, Q), call_us, agree


def bench(name, duration, repeat, baumgarte) -> dict:
    mech = prr_dyn.load(name)
    if mujoco_check._qpos_index_of_v(mech).size != mech.model.nv:
        raise InputValueError(f"{mech.name}: a joint with more than one configuration coordinate "
                              "(spherical, unbounded revolute): MuJoCo's qpos is not Pinocchio's q "
                              "one to one and the loop gaps would not compare")
    forces, q_a0, q_guess = open_loop_input(mech)
    sim, run, step_us, gap = project(mech, forces, q_a0, q_guess, duration, repeat)
    out = {"model": mech.name, "duration_s": duration,
           "travel": float(np.abs(run.q - run.q[0]).max()),
           "plant_step_us": step_us, "plant_step_gap_m": gap}
    for key, default in (("mujoco_default", True), ("mujoco_matched", False)):
        us, g, h = mujoco_anchor(mech, run, duration, repeat, default)
        out.update({f"{key}_us": us, f"{key}_gap_m": g, f"{key}_timestep_s": h})
    us, g, call_us, agree = pinocchio_anchor(mech, sim, run, repeat, baumgarte)
    out.update({"pinocchio_rk4_us": us, "pinocchio_rk4_gap_m": g, "pinocchio_call_us": call_us,
                "pinocchio_rk4_floor_us": 4 * call_us,
                "pinocchio_baumgarte_omega": baumgarte,
                "pinocchio_vs_plant_acceleration_rel": agree})
    out["ratios"] = {f"{a}_over_plant_step": out[f"{a}_us"] / step_us
                     for a in ANCHORS + ("pinocchio_rk4_floor",)}
    return out


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import mujoco
    return {"cpu": cpu, "cores": os.cpu_count(), "load_average": list(os.getloadavg()),
            "python": platform.python_version(), "mujoco": mujoco.__version__,
            "pinocchio": pin.__version__}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("models", nargs="*", default=list(MODELS))
    p.add_argument("--json", action="store_true")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--duration", type=float, default=0.5, help="simulated time per run (s)")
    p.add_argument("--baumgarte", type=float, default=10.0,
                   help="ω (rad/s) of the Pinocchio anchor's Baumgarte gains Kp = ω², Kd = 2ω "
                        "(with an explicit RK4 a larger ω raises the gap: the corrector acts on "
                        "the stages' own O(h²) departure from the loops)")
    a = p.parse_args(argv)
    if a.repeat < 1 or not a.duration >= 0.01 or not a.baumgarte >= 0:
        p.error("--repeat must be ≥ 1, --duration ≥ 0.01 s (a few of MuJoCo's default steps) "
                "and --baumgarte ≥ 0")
    info = machine()
    rows = {}
    for name in a.models:
        try:
            rows[name] = bench(name, a.duration, a.repeat, a.baumgarte)
        except PrrDynError as exc:
            print(f"bench_anchors: {name}: {type(exc).__name__}: {exc}", file=sys.stderr)
            return 2
    info["load_average_end"] = list(os.getloadavg())
    loaded = max(info["load_average"][0], info["load_average_end"][0]) > info["cores"]
    report = {"machine": info, "under_load": loaded, "models": rows}
    if a.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"CPU µs per 1 ms of simulated time (best of {a.repeat}, {a.duration:g} s runs); "
          f"loop gap max |Φ| (m)")
    print(f"{info['cpu']}, {info['cores']} cores, load average {info['load_average'][0]:.1f} "
          f"(start) {info['load_average_end'][0]:.1f} (end)"
          + ("; MEASURED UNDER LOAD: timings inflated" if loaded else ""))
    print("| model | travel (m, rad) | project step | MuJoCo default | MuJoCo matched | Pinocchio RK4 | "
          "Pinocchio 4 calls (RK4 floor) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows.values():
        rt = r["ratios"]
        cells = [f"{r['travel']:.2g}", f"{r['plant_step_us']:.1f} µs, gap {r['plant_step_gap_m']:.1e}"]
        cells += [f"{r[f'{k}_us']:.1f} µs ({rt[f'{k}_over_plant_step']:.2f}×), gap {r[f'{k}_gap_m']:.1e}"
                  for k in ANCHORS]
        cells.append(f"{r['pinocchio_rk4_floor_us']:.1f} µs "
                     f"({rt['pinocchio_rk4_floor_over_plant_step']:.2f}×)")
        print(f"| {r['model']} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
