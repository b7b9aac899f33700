"""Many closed-loop runs in one call: ``simulate_batch``.

Runs of one experiment and one built-in controller that differ in the
encoder noise seed, the controller options (gains), the plant (payload,
drive armature, friction and lag, force limits, computation delay) or the initial joint position
run side by side through the compiled loop (:mod:`prr_dyn.simulation.loop`),
the chunks mapped over the runs with CasADi's ``map(..., "thread")`` on
``threads`` threads. Each run is the run :meth:`Simulator.run` would make
with the same inputs (tests/test_batch.py checks one against it).

Every argument is checked before any compiled call: list-valued arguments
must all have the same length (or one entry, broadcast), options must keep
the law's structure (e.g. the same ``feedforward``), and plants, initial
positions and the packed states and parameters must be finite where they
must (force limits may be inf). Errors are :class:`InputValueError`.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from prr_dyn.control import base, registry
from prr_dyn.control.laws import reference_rows
from prr_dyn.errors import InputValueError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from prr_dyn.simulation.config import PlantConfig, SensorConfig
    from prr_dyn.simulation.experiment import Setup

__all__ = ["BatchResult", "simulate_batch", "estimate_summary", "ESTIMATE_BAND"]


@dataclass
class BatchResult:
    """``metrics``: name → array over the runs ((B,) for a number, (B, n) for
    a per-joint list; :func:`prr_dyn.simulation.metrics.compute`);
    ``results``: the runs' :class:`~prr_dyn.simulation.simulator.SimResult`
    (``signals=True``) or None; ``wall_s``: wall time of the compiled loops
    (s); ``samples``: samples per run; ``dt`` (s); ``cpu_s``: process CPU
    time of the compiled loops, every thread (s); ``estimates``: for a law
    that estimates parameters θ (A-S, adaptive), :func:`estimate_summary`
    of each run stacked ((B, p) arrays, ``names`` once), else None;
    ``logs`` (with ``signals=True``): per run the compiled law's logged
    quantities at every sample, {name: (N, ...) array} (e.g. the
    synchronized laws' ``eps`` ε and ``estar`` e*, (3.5)-(3.6)), else None;
    ``controllers`` (with ``signals=True``): the runs' controller objects (their gains)."""
    metrics: dict
    results: list | None
    wall_s: float
    runs: int
    samples: int
    dt: float
    cpu_s: float = float("nan")
    estimates: dict | None = None
    logs: list | None = None
    controllers: list | None = None

    @property
    def real_time_factor(self) -> float:
        """Simulated time of all runs over wall time."""
        return self.runs * (self.samples - 1) * self.dt / self.wall_s if self.wall_s > 0 else float("inf")

    @property
    def us_per_sample(self) -> float:
        """Wall time per simulated sample, over all runs (µs)."""
        return 1e6 * self.wall_s / max(self.runs * (self.samples - 1), 1)


#: Relative band of the estimates' convergence time (:func:`estimate_summary`): 5 %.
ESTIMATE_BAND = 0.05


def estimate_summary(t: ArrayLike, theta_hat: ArrayLike, theta_true: ArrayLike, active: ArrayLike,
                     band: float = ESTIMATE_BAND) -> dict:
    """What a run's estimates did: ``final`` θ̂ at the last sample,
    ``true`` the plant's θ (set units), ``error_percent`` 100 (θ̂ − θ)/θ at
    the end (NaN where θ = 0), ``final_abs`` θ̂ − θ at the end (set units),
    ``within_band_s`` the time from which θ̂ stays within ``band`` of θ
    (:func:`~prr_dyn.simulation.metrics.time_in_band`: inf if not at the
    end, NaN where θ = 0), ``projection_active_samples`` (samples where the
    box or the consistency projection changed θ̂). ``theta_hat`` (N, p) at
    ``t`` (N,) s; ``active`` (N,) entries changed per sample."""
    from prr_dyn.simulation.metrics import time_in_band
    th, true = np.asarray(theta_hat, float), np.asarray(theta_true, float)
    pct = np.where(true != 0, 100.0 * (th[-1] - true) / np.where(true != 0, true, 1.0), np.nan)
    return {"final": th[-1].copy(), "true": true, "error_percent": pct, "final_abs": th[-1] - true,
            "within_band_s": time_in_band(t, th, true, band),
            "projection_active_samples": int(np.count_nonzero(np.asarray(active)))}


def _as_list(value: Any, name: str) -> tuple[list[Any], bool]:
    """(list, is_list): a list/tuple argument as given, anything else as one entry."""
    if isinstance(value, (list, tuple)):
        if not value:
            raise InputValueError(f"simulate_batch: {name} is an empty list")
        return list(value), True
    return [value], False


def _batch_size(args: dict, runs: int | None) -> int:
    sizes = {k: len(v) for k, (v, is_list) in args.items() if is_list}
    if runs is not None:
        if not (isinstance(runs, (int, np.integer)) and runs >= 1):
            raise InputValueError(f"simulate_batch: runs must be an integer >= 1, got {runs!r}")
        sizes["runs"] = int(runs)
    distinct = set(sizes.values())
    if len(distinct) > 1:
        raise InputValueError("simulate_batch: batch sizes do not match: "
                              + ", ".join(f"{k} has {v}" for k, v in sizes.items()))
    return distinct.pop() if distinct else 1


def _finite(name: str, a: ArrayLike, allow_inf: bool = False) -> None:
    from prr_dyn.simulation.loop import check_finite
    check_finite(f"simulate_batch: {name}", a, allow_inf)


def simulate_batch(experiment: str | Setup, controller: str = "as", *, seeds: int | list[int] | None = None,
                   controller_options: dict | list[dict] | None = None,
                   plants: PlantConfig | list[PlantConfig] | None = None, q0: ArrayLike | None = None,
                   runs: int | None = None, payload: bool = False, sensors: SensorConfig | None = None,
                   signals: bool = False, threads: int | None = None) -> BatchResult:
    """Run a batch of closed loops of ``experiment`` (a preset name, an
    experiment file or a :class:`~prr_dyn.simulation.experiment.Setup`) under the built-in
    ``controller``.

    ``seeds``: int or list of ints (encoder noise; default the sensors');
    ``controller_options``: dict or list of dicts (registry options, e.g.
    gains); ``plants``: a :class:`~prr_dyn.simulation.simulator.PlantConfig`
    or a list (default the setup's); ``q0``: (n,) or (B, n) initial actuated
    position (m | rad; default the reference's start); ``runs``: B when no
    argument is a list. ``signals=True`` keeps every run's SimResult, the
    law's logs and the controllers.
    ``threads``: default the number of CPUs.

    Parameters
    ----------
    experiment : str or Setup
        A preset name or an experiment file
        (:func:`prr_dyn.simulation.experiment.setup`), or a setup.
    controller : str, optional
        A registry name with a compiled law
        (:data:`prr_dyn.control.registry.CONTROLLERS`); default ``"as"``.
    seeds : int or list of int, optional
        Encoder-noise seeds (≥ 0); default the sensors' seed.
    controller_options : dict or list of dict, optional
        Registry options per run (gains, in the units of each law); they
        must keep the law's structure.
    plants : PlantConfig or list of PlantConfig, optional
        The plant per run; default the setup's.
    q0 : array_like, shape (n,) or (B, n), optional
        Initial actuated position (m | rad); default the reference's start.
    runs : int, optional
        Number of runs B when no argument is a list.
    payload : bool, optional
        With a preset name: the preset's payload plant.
    sensors : SensorConfig, optional
        Encoder quantization and noise; default :class:`SensorConfig()`.
    signals : bool, optional
        Keep every run's :class:`~prr_dyn.simulation.simulator.SimResult`,
        the compiled law's logs and the controllers.
    threads : int, optional
        Threads of the mapped compiled loop; default the number of CPUs.

    Returns
    -------
    BatchResult
        Metrics per run (:func:`prr_dyn.simulation.metrics.compute`), the
        runs' signals if asked, wall and CPU time (s), estimate summaries.

    Raises
    ------
    InputValueError
        List arguments of different lengths or empty, a bad seed, option,
        plant, start or thread count, non-finite inputs, or a controller
        without a compiled law.
    ClosureError
        The loop does not close at a start or during a run.
    """
    from prr_dyn.model.geometry import as_geometry
    from prr_dyn.simulation import experiment as experiments
    from prr_dyn.simulation import loop, metrics
    from prr_dyn.simulation.simulator import PlantConfig, SensorConfig, Simulator
    from prr_dyn.symbolic.step import FRICTION_FIELDS

    st = experiments.setup(experiment, payload=payload) if isinstance(experiment, str) else experiment
    mech, ref, n = st.mech, st.reference, st.mech.n
    args = {"seeds": _as_list(seeds, "seeds"),
            "controller_options": _as_list(controller_options or {}, "controller_options"),
            "plants": _as_list(plants if plants is not None else st.plant, "plants")}
    q0a = None
    if q0 is not None:
        q0a = np.asarray(q0, float)
        if q0a.ndim == 1:
            q0a = q0a[None, :]
        if q0a.ndim != 2 or q0a.shape[1] != n:
            raise InputValueError(f"simulate_batch: q0 must be ({n},) or (B, {n}), got {np.shape(q0)}")
        _finite("q0", q0a)
        args["q0"] = (list(q0a), q0a.shape[0] > 1)
    B = _batch_size(args, runs)

    def pick(key: str, i: int) -> Any:
        """Run ``i``'s entry of ``args[key]``: its own, or the one shared by all runs."""
        values, per_run = args[key]
        return values[i] if per_run else values[0]

    for s in args["seeds"][0]:
        if s is not None and not (isinstance(s, (int, np.integer)) and s >= 0):
            raise InputValueError(f"simulate_batch: seeds must be integers >= 0, got {s!r}")
    for o in args["controller_options"][0]:
        if not isinstance(o, dict):
            raise InputValueError(f"simulate_batch: controller_options entries must be dicts, got {o!r}")
    for i, p in enumerate(args["plants"][0]):
        if not isinstance(p, PlantConfig):
            raise InputValueError(f"simulate_batch: plants[{i}] is not a PlantConfig")
        if p.pi.shape != (10 * (mech.model.njoints - 1),):
            raise InputValueError(f"simulate_batch: plants[{i}].pi must have "
                                  f"{10 * (mech.model.njoints - 1)} entries, got {p.pi.shape}")
        for f in ("armature", "force_limit"):
            if np.shape(getattr(p, f)) != (n,):
                raise InputValueError(f"simulate_batch: plants[{i}].{f} must have {n} entries")
        if p.friction.n != n:
            raise InputValueError(f"simulate_batch: plants[{i}].friction must be for {n} drives")
        _finite(f"plants[{i}].pi", p.pi)
        _finite(f"plants[{i}].armature", p.armature)
        for f in FRICTION_FIELDS:
            _finite(f"plants[{i}].friction.{f}", getattr(p.friction, f))
        _finite(f"plants[{i}].force_limit", p.force_limit, allow_inf=True)
    sensors = sensors or SensorConfig()
    if not isinstance(sensors, SensorConfig):
        raise InputValueError("simulate_batch: sensors must be a SensorConfig")
    threads = int(threads or os.cpu_count() or 1)
    if threads < 1:
        raise InputValueError(f"simulate_batch: threads must be >= 1, got {threads}")

    sim = Simulator(mech, st.plant, sensors, dt=st.dt)
    N = len(ref)
    rows = reference_rows(ref)
    d = sensors.resolution
    # per distinct controller, plant, start and first reading, computed once
    # (a seed sweep shares all but the noise): controller → (object, law,
    # parameters); plant → γ and its start; (controller, y0) → initial state
    controllers, geometries, plant_vectors, states = {}, {}, {}, {}
    law: Any = None
    acc0: Any
    p_law: Any
    p_plant: Any
    starts: list[dict]
    acc0, p_law, p_plant, plants_used, ctrls, starts = [], [], [], [], [], []
    start_of = []                                # index in starts of each run's start
    data = np.empty((B, N - 1, rows.shape[1] + n))
    data[:, :, :rows.shape[1]] = rows[:N - 1]
    for i in range(B):
        opts = pick("controller_options", i)
        key = repr(sorted(opts.items()))
        plant = pick("plants", i)
        if key not in controllers:
            model = base.ControllerModel(mech, plant.armature, resources=sim.res)
            ctx = base.ControllerContext(mech, model, st.dt, plant.force_limit, st.experiment, ref,
                                         sensors=sensors)
            ctrl = registry.make(controller, ctx, **opts)
            lw = loop.law_of(ctrl)
            if lw is None:
                raise InputValueError(f"simulate_batch: controller {controller!r} has no compiled law: "
                                      f"{loop.why_not(ctrl, ref)}")
            if law is not None and lw.key != law.key:
                raise InputValueError(f"simulate_batch: controller_options[{i}] = {opts} change the "
                                      "structure of the law (e.g. feedforward); run them in separate "
                                      "batches")
            law = law or lw
            controllers[key] = (ctrl, lw.params_of(ctrl))
        ctrl, pl = controllers[key]
        noise = sim.noise(N, pick("seeds", i))
        qa = ref.q[0].copy() if "q0" not in args else np.array(pick("q0", i))
        if id(plant) not in geometries:
            geometries[id(plant)] = as_geometry(mech, plant.geometry)     # closed for its geometry
        gamma = geometries[id(plant)]
        if not starts or "q0" in args or not np.array_equal(gamma, starts[-1]["geometry"]):
            starts.append(sim.start(ref, q0=qa, geometry=gamma))
        start = starts[-1]
        start_of.append(len(starts) - 1)
        y0 = sim.first_reading(qa, noise[0])
        sk = (key, y0.tobytes(), len(starts) - 1)
        if sk not in states:                     # reset is a function of (controller, y0) only
            ctrl.reset(0.0, y0, ref.sample(0))
            states[sk] = loop.initial_state(law.state_of(ctrl), qa, start["v_a"], start["full"], y0)
        acc0.append(states[sk])
        p_law.append(pl)
        pk = (id(plant), len(starts) - 1)
        if pk not in plant_vectors:
            plant_vectors[pk] = loop.plant_vector(plant, st.dt, d, start["geometry"])
        p_plant.append(plant_vectors[pk])
        data[i, :, rows.shape[1]:] = noise[1:N]
        plants_used.append(plant)
        ctrls.append(ctrl)
    acc0, p_law, p_plant = np.array(acc0), np.array(p_law), np.array(p_plant)
    _finite("initial states", acc0)
    _finite("controller parameters", p_law, allow_inf=True)
    _finite("plant parameters", p_plant, allow_inf=True)

    # runs of plants without calibration errors go through the loop whose step
    # folds them out, the others through the one that models them: each run is
    # its single compiled run (Simulator.run), to the last bit
    with_errors = np.array([bool(np.any(starts[start_of[i]]["geometry"])) for i in range(B)])
    groups = {flag: np.flatnonzero(with_errors == flag) for flag in (False, True)}
    loops = {flag: loop.compiled_loop(law, sim.res, mech, geometry=flag)
             for flag, idx in groups.items() if idx.size}
    cl = next(iter(loops.values()))           # the law and the output layout: either
    t = np.arange(N) * st.dt
    pose0 = np.vstack([sim.poses(s["full"][None], s["geometry"]) for s in starts])[start_of]
    for flag, c in loops.items():            # build the mapped functions before the clock starts
        for K in loop.CHUNKS:
            c.batch(K, min(groups[flag].size, loop.GROUP_PER_THREAD * threads), threads)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    acc, outputs = np.zeros((B, cl.n_acc)), np.zeros((B, cl.n_out, N - 1))
    for flag, c in loops.items():
        idx = groups[flag]
        acc[idx], outputs[idx] = c.iterate(acc0[idx], data[idx], p_law[idx], p_plant[idx], runs=idx.size,
                                           threads=threads, stop_on_failure=False)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    table: dict[str, list]
    results: list | None
    estimates: dict[str, Any]
    table, results, estimates = {}, [] if signals else None, {}
    law_logs: list | None = [] if signals else None
    S, nv = law.state.size, mech.model.nv
    fl = cl.final
    for i in range(B):
        out = cl.split_outputs(outputs[i])
        loop.raise_first_failure(mech, t, out, ctrls[i])
        s0, end = acc0[i], cl.split_state(acc[i])
        fl.inputs[0][:], fl.inputs[1][:], fl.inputs[2][:], fl.inputs[3][:] = \
            end["x"], end["y"], rows[N - 1], p_law[i]
        fl.eval()              # the law at the last reading (its force is never applied)
        logs = np.vstack([out["log"], fl.outputs[2]])
        if law_logs is not None:
            law_logs.append({k: law.log.columns(logs, k) for k in law.log.names()})
        if "theta" in law.log.names() and hasattr(ctrls[i], "theta_true"):
            est = estimate_summary(t, law.log.columns(logs, "theta"),
                                   ctrls[i].theta_true(plants_used[i].pi, plants_used[i].friction),
                                   law.log.columns(logs, "active")[:, 0])
            for k, v in est.items():
                estimates.setdefault(k, []).append(v)
        lim = plants_used[i].force_limit
        tau_last = fl.outputs[0].copy()
        tau_applied = loop.last_applied(plants_used[i], tau_last, end["held"], end["lag"], st.dt)
        res = sim.result(ctrls[i], t, np.vstack([s0[S:S + n], out["q"]]),
                         np.vstack([s0[S + n:S + 2 * n], out["dq"]]),
                         np.vstack([s0[S + 2 * n:S + 2 * n + nv], out["q_full"]]),
                         np.vstack([out["y"], end["y"]]), np.vstack([out["tau_cmd"], tau_last]),
                         np.vstack([out["tau"], tau_applied]),
                         np.concatenate([[0.0], out["residual"]]),
                         np.concatenate([[0.0], out["velocity_residual"]]), wall / B,
                         pose=np.vstack([pose0[i], out["pose"]]),
                         geometry=starts[start_of[i]]["geometry"])
        m = metrics.compute(mech, res, ref, lim)
        for k, v in m.items():
            table.setdefault(k, []).append(v)
        if results is not None:
            results.append(res)
    if estimates:
        estimates = {k: np.array(v) for k, v in estimates.items()}
        estimates["names"] = tuple(ctrls[0].pset.names)
    return BatchResult({k: np.array(v) for k, v in table.items()}, results, wall, B, N, st.dt, cpu,
                       estimates or None, law_logs, ctrls if signals else None)
