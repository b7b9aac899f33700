"""The closed loop as compiled functions: controller law + drive + plant step + encoder.

One loop sample k (the body, a ``casadi.Function``)::

    τ_k, x_c⁺, log_k = law(x_c, y_k, r_k, p_c)           compiled law (prr_dyn.control.laws)
    τ̄_k = clip(τ_k, ±force_limit)                        the drive (zero-order hold)
    c_k = τ̄_k (delay 0) or c_k = h_k, h_k+1 = τ̄_k (delay 1; h_0 = 0)
    u_k = c_k + β (ℓ_k − c_k), ℓ_k+1 = a ℓ_k + (1 − a) c_k   drive lag (ℓ_0 = 0)
    q_a, q̇_a, q ← step(q_a, q̇_a, q, u_k, π, ..., n_k+1)  plant step (prr_dyn.symbolic.step)
    y_k+1 = δ·round((q_a + n_k+1)/δ)                     encoder, inside the step

with the state (x_c, q_a, q̇_a, q, y, h, ℓ) carried from sample to sample (h
the force the drive holds for the next interval under a one-sample
computation delay, ``PlantConfig.delay``; ℓ the current loop's output at
the sample instant, ``PlantConfig.drive_lag``, whose exact discretization
(a, β) at Δt is in the plant input: :mod:`prr_dyn.model.drive_lag`), the
reference rows r_k and the noise n_k+1 given as input sequences (the noise
drawn by the same seeded generator as the Python loop, so both loops read
the same encoder values). CasADi's ``mapaccum`` iterates the body over
chunks of :data:`CHUNKS` samples in generated C; a run is a handful of
calls (the largest chunks first), and ``map(..., "thread")`` of the same
chunks runs many experiments side by side (:mod:`prr_dyn.simulation.batch`).

Everything is compiled once per mechanism, controller structure and
substep count into one shared library (cached on disk like the model's,
:func:`prr_dyn.symbolic.build.load_library`, the one compile path), with
that path's flag policy (a source above 1 MB, a 6-UPS's, at -O0: cold
compile time first) unless ``$PRR_DYN_O1`` is set: then at -O1, an opt-in
for speed (:func:`~prr_dyn.symbolic.resources.opt_in_flags`, re-exported
here; the simulator's plant step library too).
"""
from __future__ import annotations

import hashlib
import weakref
from pathlib import Path

import casadi as ca
import numpy as np

from prr_dyn.errors import ClosureError, InputValueError
from prr_dyn.model.drive_lag import lag_coefficients, lag_step
from prr_dyn.symbolic import build, codegen
from prr_dyn.symbolic.fast import Compiled, FastFunction
from prr_dyn.symbolic.resources import OPT_IN_FLAGS, opt_in_flags
from prr_dyn.symbolic.step import FRICTION_FIELDS, friction_vector, symbolic_step

__all__ = ["CompiledLoop", "compiled_loop", "CHUNKS", "plant_vector", "initial_state", "last_applied",
           "check_finite", "opt_in_flags", "OPT_IN_FLAGS"]

#: Chunk lengths (samples) of the compiled iteration, largest first: a run
#: of N samples takes ⌊(N−1)/100⌋ + (digit sums) calls, at most 27 besides
#: the hundreds.
CHUNKS = (100, 10, 1)

#: Runs per thread in one mapped call of a batch (a group); the mapped
#: functions are built per group size, not per batch size.
GROUP_PER_THREAD = 8

def plant_vector(plant, dt: float, resolution: float, geometry) -> np.ndarray:
    """[π, armature, friction (5n, :func:`~prr_dyn.symbolic.step.friction_vector`),
    h, resolution, force_limit, delay, the drive lag's (a, β) at h
    (:func:`~prr_dyn.model.drive_lag.lag_coefficients`), γ] of a
    :class:`~prr_dyn.simulation.simulator.PlantConfig` (the loop's plant input);
    ``geometry``: its checked calibration errors γ (``Simulator.start(...)["geometry"]``)."""
    return np.concatenate([plant.pi, plant.armature, friction_vector(plant.friction),
                           [dt, resolution], plant.force_limit, [float(plant.delay)],
                           lag_coefficients(plant.drive_lag, dt), geometry])


def check_finite(what: str, a, allow_inf: bool = False) -> None:
    """:class:`InputValueError` naming ``what`` and the first index if ``a``
    holds NaN (or ±inf unless ``allow_inf``: force limits may be inf): the
    compiled loop is never called on a non-finite state or parameter."""
    a = np.asarray(a, float)
    bad = np.isnan(a) if allow_inf else ~np.isfinite(a)
    if bad.any():
        raise InputValueError(f"{what} holds {'NaN' if allow_inf else 'NaN or inf'} "
                              f"at index {int(np.flatnonzero(bad.ravel())[0])}")


def initial_state(x_c, q_a, v_a, full, y0) -> np.ndarray:
    """The loop's accumulator at sample 0: (x_c, q_a, q̇_a, q, y_0, h_0 = 0, ℓ_0 = 0)."""
    return np.concatenate([x_c, q_a, v_a, full, y0, np.zeros(2 * np.size(q_a))])


def last_applied(plant, tau_last, held, lag, dt: float) -> np.ndarray:
    """The force logged as applied at the last sample (never integrated):
    the clipped τ_{N−1}, or with a delay the held τ̄_{N−2}, through the
    drive lag from its output ``lag`` (ℓ_{N−1})."""
    lim = plant.force_limit
    c = held if plant.delay == 1 else np.minimum(np.maximum(tau_last, -lim), lim)
    return lag_step(c, lag, *lag_coefficients(plant.drive_lag, dt))[0]


class CompiledLoop:
    """The compiled loop of one law: ``chunks[K]`` iterates K samples,
    ``law`` is the law alone (for the last sample), a :class:`FastFunction`."""

    def __init__(self, law, mech, functions: dict, backend: str, library):
        self.law, self.mech, self.backend, self.library = law, mech, backend, library
        self.functions = functions
        self.final = FastFunction(functions["law"])
        n, nv = mech.n, mech.model.nv
        self.n, self.nv = n, nv
        self.n_acc = law.state.size + 2 * n + nv + 3 * n
        self.m = len(mech.task_coordinates)
        self.n_out = 3 * n + 3 + law.log.size + 2 * n + nv + self.m

    def batch(self, K: int, runs: int, threads: int):
        """The chunk of K samples mapped over ``runs`` experiments on ``threads`` threads."""
        key = (K, runs, threads)
        cache = self.__dict__.setdefault("_batch", {})
        if key not in cache:
            f = self.functions[f"chunk{K}"]
            cache[key] = FastFunction(f.map(runs, "thread", threads) if runs > 1 else f)
        return cache[key]

    def split_outputs(self, out: np.ndarray) -> dict:
        """Per-sample outputs (n_out, N) → named (N, ...) arrays: reading y_k,
        commanded and applied τ_k, then the plant at k+1 (residuals, converged,
        q_a, dq_a, q_full, task pose) and the law's log of sample k."""
        n, nv, L = self.n, self.nv, self.law.log.size
        o = out.T
        b = 3 * n + 3 + L
        return {"y": o[:, :n], "tau_cmd": o[:, n:2 * n], "tau": o[:, 2 * n:3 * n],
                "residual": o[:, 3 * n], "velocity_residual": o[:, 3 * n + 1],
                "converged": o[:, 3 * n + 2], "log": o[:, 3 * n + 3:b],
                "q": o[:, b:b + n], "dq": o[:, b + n:b + 2 * n], "q_full": o[:, b + 2 * n:b + 2 * n + nv],
                "pose": o[:, b + 2 * n + nv:b + 2 * n + nv + self.m]}

    def split_state(self, acc: np.ndarray) -> dict:
        """An accumulator (n_acc,) → x_c, q_a, dq_a, q_full, y, held (the
        clipped force of the last sample, applied next under a delay), lag
        (the drive lag's output at the sample)."""
        s, n, nv = self.law.state.size, self.n, self.nv
        b = s + 2 * n + nv
        return {"x": acc[:s], "q": acc[s:s + n], "dq": acc[s + n:s + 2 * n],
                "q_full": acc[s + 2 * n:b], "y": acc[b:b + n], "held": acc[b + n:b + 2 * n],
                "lag": acc[b + 2 * n:]}

    def iterate(self, acc0, data, p_law, p_plant, *, runs: int = 1, threads: int = 1,
                stop_on_failure: bool = True):
        """Run ``steps`` samples from the accumulators ``acc0`` (runs, n_acc);
        ``data`` (runs, steps, d): reference row and next noise per sample.
        Returns (final accumulators (runs, n_acc), outputs (runs, n_out, steps)).
        With ``stop_on_failure`` it stops after the chunk in which a plant step
        or a closure solve of the controller failed (``converged`` or
        ``model_ok`` not 1: fewer columns). Many runs go in groups of
        :data:`GROUP_PER_THREAD` × ``threads``, each group one mapped call
        per chunk (the last group padded with copies of its last run)."""
        data = np.asarray(data, float).reshape(runs, -1, np.shape(data)[-1])
        acc = np.asarray(acc0, float).reshape(runs, self.n_acc)
        pl = np.asarray(p_law, float).reshape(runs, -1)
        pp = np.asarray(p_plant, float).reshape(runs, -1)
        G = min(runs, GROUP_PER_THREAD * threads)
        if G == runs:
            return self._iterate(acc, data, pl, pp, runs, threads, stop_on_failure)
        accs, outs = [], []
        for lo in range(0, runs, G):
            idx = np.minimum(np.arange(lo, lo + G), runs - 1)
            a, o = self._iterate(acc[idx], data[idx], pl[idx], pp[idx], G, threads, False)
            m = min(G, runs - lo)
            accs.append(a[:m])
            outs.append(o[:m])
        return np.concatenate(accs), np.concatenate(outs)

    def _iterate(self, acc, data, pl, pp, runs, threads, stop_on_failure):
        steps = data.shape[1]
        acc = acc.copy()
        outputs = np.zeros((runs, self.n_out, steps))
        k = 0
        ok_rows = [3 * self.n + 2, 3 * self.n + 3]
        while k < steps:
            K = next(c for c in CHUNKS if c <= steps - k)
            f = self.batch(K, runs, threads)
            fi = f.inputs
            fi[0][:] = acc.ravel()
            fi[1][:] = data[:, k:k + K, :].ravel()
            fi[2][:] = pl.ravel()
            fi[3][:] = pp.ravel()
            f.eval()
            acc = f.outputs[0].reshape(runs, self.n_acc).copy()
            outputs[:, :, k:k + K] = f.outputs[1].reshape(self.n_out, K, runs, order="F").transpose(2, 0, 1)
            k += K
            if stop_on_failure and (outputs[:, ok_rows, k - K:k] != 1.0).any():
                return acc, outputs[:, :, :k]
        return acc, outputs


def _body(law, step_fun, pose_fun, mech):
    n, nv = mech.n, mech.model.nv
    n_pi = step_fun.size1_in(4)
    nf = len(FRICTION_FIELDS) * n
    n_g = step_fun.size1_in(step_fun.n_in() - 1)           # γ, the step's last input
    s = law.state.size
    Acc = ca.MX.sym("acc", s + 2 * n + nv + 3 * n)
    D = ca.MX.sym("d", law.ref.size + n)
    PL = ca.MX.sym("p_law", law.params.size)
    PP = ca.MX.sym("p_plant", n_pi + n + nf + 2 + n + 3 + n_g)
    xc, qa, va = Acc[:s], Acc[s:s + n], Acc[s + n:s + 2 * n]
    b = s + 2 * n + nv
    full, y, held, lag = Acc[s + 2 * n:b], Acc[b:b + n], Acc[b + n:b + 2 * n], Acc[b + 2 * n:]
    r, noise = D[:law.ref.size], D[law.ref.size:]
    pi, arm, fric = PP[:n_pi], PP[n_pi:n_pi + n], PP[n_pi + n:n_pi + n + nf]
    e = n_pi + n + nf
    h, res, lim, delay = PP[e], PP[e + 1], PP[e + 2:e + 2 + n], PP[e + 2 + n]
    lag_a, lag_b = PP[e + 3 + n], PP[e + 4 + n]
    gam = PP[e + 5 + n:]
    tau, xc1, lg = law.function(xc, y, r, PL)
    tau_c = ca.fmin(ca.fmax(tau, -lim), lim)
    cmd = ca.if_else(delay > 0.5, held, tau_c)         # a selection: exact for either delay
    tau_a, lag1 = lag_step(cmd, lag, lag_a, lag_b)     # (0, 0): tau_a = cmd exactly
    q1, v1, full1, resid, vres, ok, y1 = step_fun(qa, va, full, tau_a, pi, arm, fric, h, noise, res, gam)
    acc1 = ca.vertcat(xc1, q1, v1, full1, y1, tau_c, lag1)
    out = ca.vertcat(y, tau, tau_a, resid, vres, ok, lg, q1, v1, full1, pose_fun(full1, gam))
    return ca.Function("body", [Acc, D, PL, PP], [acc1, out], ["acc", "d", "p_law", "p_plant"],
                       ["acc_next", "out"])


def loop_functions(law, res, mech, geometry: bool = False) -> dict:
    """name → casadi.Function: ``chunk<K>`` for K in :data:`CHUNKS` and ``law``;
    ``geometry``: with the plant step that models calibration errors
    (:meth:`~prr_dyn.symbolic.resources.Resources.step_for`). A compiled
    step library's ``step`` and ``plant_pose`` are called as they are (its
    externals: the loop's C calls them, compiled once for every law);
    on the VM the loop holds their symbolic graphs."""
    lib = res.step_for(np.ones(1) if geometry else np.zeros(1))
    if lib.backend == "compiled":
        step_fun, pose_fun = lib.functions["step"], lib.functions["plant_pose"]
    else:
        sym = symbolic_step(lib, mech, res.funcs)
        step_fun, pose_fun = sym.step, sym.plant_pose
    body = _body(law, step_fun, pose_fun, mech)
    out = {"law": law.function}
    for K in CHUNKS:
        acc, d, pl, pp = (ca.MX.sym(nm, body.size1_in(i), 1 if i != 1 else K)
                          for i, nm in enumerate(("acc", "d", "p_law", "p_plant")))
        F = body.mapaccum(f"iter{K}", K)
        a, o = F(acc, d, ca.repmat(pl, 1, K), ca.repmat(pp, 1, K))
        out[f"chunk{K}"] = ca.Function(f"chunk{K}", [acc, d, pl, pp], [a[:, K - 1], o],
                                       ["acc", "d", "p_law", "p_plant"], ["acc_out", "out"])
    return out


_LOOPS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _law_sources() -> bytes:
    """sha256 of the sources of :mod:`prr_dyn.control.laws` and this module."""
    from prr_dyn.control import laws
    h = hashlib.sha256()
    for f in sorted(Path(laws.__file__).parent.glob("*.py")) + [Path(__file__)]:
        h.update(f.name.encode() + f.read_bytes())
    return h.digest()


def compiled_loop(law, res, mech, *, cache=None, geometry: bool = False) -> CompiledLoop:
    """The :class:`CompiledLoop` of ``law`` (built and compiled once, cached
    in memory and, through :func:`prr_dyn.symbolic.build.load_library`, on
    disk; CasADi's VM if the plant step is not compiled or no compiler works).
    ``geometry``: for plants with calibration errors (γ ≠ 0), whose step
    models them (another library)."""
    per = _LOOPS.setdefault(mech, {})
    key = law.key + (res.step.substeps,) + (("geometry",) if geometry else ())
    if key in per:
        return per[key]
    names = ("law",) + tuple(f"chunk{K}" for K in CHUNKS)
    step_lib = res.step_for(np.ones(1) if geometry else np.zeros(1))
    if step_lib.backend == "compiled":
        prefix = f"{codegen.c_prefix(mech)}_loop_{law.name}"
        # the law's structure (sizes, parameter set, options), the code that
        # derives it (the laws and this module; the model's is in the key) and
        # the step library it calls (its name holds its own key) select the library
        tag = hashlib.sha256(repr(key).encode() + _law_sources()
                             + Path(step_lib.library).name.encode()).hexdigest()[:16]
        lib = build.load_library(mech, lambda: loop_functions(law, res, mech, geometry), prefix,
                                 f"{prefix}_{tag}", names=names, cache=cache,
                                 what=f"the compiled {law.name} loop", one_file=True,
                                 flags=opt_in_flags(), link=(Path(step_lib.library).resolve(),))
    else:
        lib = Compiled(loop_functions(law, res, mech, geometry), "vm", None)
    loop = CompiledLoop(law, mech, lib.functions, lib.backend, lib.library)
    per[key] = loop
    return loop


def raise_first_failure(mech, t, out, controller=None) -> None:
    """Raise the Python loop's error at the first failed sample of ``out``, if
    any: a closure that did not converge (controller model or plant) or, for
    a controller with a parameter estimator, a commanded force that is not
    finite: θ̂ left the finite numbers, which the reference's estimator
    reports (the drive's clip would hide it from the plant)."""
    bad = np.flatnonzero((out["log"][:, 0] != 1.0) | (out["converged"] != 1.0))
    nan = np.flatnonzero(~np.isfinite(out["tau_cmd"]).all(axis=1))
    if len(nan) and (not bad.size or nan[0] <= bad[0]):
        raise InputValueError(controller.non_finite_message(t[int(nan[0])]))
    if bad.size:
        k = int(bad[0])
        if out["log"][k, 0] != 1.0:
            raise closure_failure(mech, t[k], out["y"][k], "controller")
        raise closure_failure(mech, t[k], out["q"][k], "plant")


def closure_failure(mech, t, q, where: str) -> ClosureError:
    """The error of the Python loop for a failed solve at time t."""
    if where == "plant":
        return ClosureError(f"{mech.name}: the closure did not converge during the step at "
                            f"t = {t:.4f} s (q_a = {q}): the motion left the workspace or met a "
                            "singularity")
    return ClosureError(f"{mech.name}: controller model: no closure at q_a = {q} (t = {t:.4f} s)")


def law_of(controller):
    """The law of a built-in controller object to compile into the loop, or
    None (not a built-in controller, or a law that runs uncompiled:
    :func:`prr_dyn.control.laws.uncompiled`)."""
    from prr_dyn.control.laws import law_for, uncompiled
    if not hasattr(controller, "context") or uncompiled(controller) is not None:
        return None
    return law_for(controller)


def why_not(controller, reference) -> str:
    """Why ``controller`` runs through the Python loop (for error messages)."""
    if reference is None:
        return "no reference was given"
    if not hasattr(controller, "context"):
        return "not a built-in controller"
    from prr_dyn.control.laws import uncompiled
    return uncompiled(controller) or "the law was not built"


def run(sim, controller, law, reference, start):
    """:meth:`Simulator.run` through the compiled loop (``start`` from
    :meth:`Simulator.start`): the same samples and readings as the Python
    loop; the controller's Python object gets the final state and logs."""
    import time

    from prr_dyn.control.laws import reference_rows
    mech, dt = sim.mech, sim.dt
    N, q_a, v_a, full, noise = (start[k] for k in ("N", "q_a", "v_a", "full", "noise"))
    cl = compiled_loop(law, sim.res, mech, geometry=bool(np.any(start["geometry"])))
    d = sim.sensors.resolution
    wall0 = time.perf_counter()
    y0 = sim.first_reading(q_a, noise[0])
    t = np.arange(N) * dt
    controller.reset(t[0], y0, reference.sample(0))
    rows = reference_rows(reference)
    acc0 = initial_state(law.state_of(controller), q_a, v_a, full, y0)
    data = np.column_stack([rows[:N - 1], noise[1:N]])
    p_law = law.params_of(controller)
    p_plant = plant_vector(sim.plant, dt, d, start["geometry"])
    check_finite(f"{law.name} law: initial state", acc0)
    check_finite(f"{law.name} law: parameters", p_law, allow_inf=True)
    acc, outputs = cl.iterate(acc0, data, p_law, p_plant)
    out = cl.split_outputs(outputs[0])
    raise_first_failure(mech, t, out, controller)
    st = cl.split_state(acc[0])
    fl = cl.final
    fl.inputs[0][:] = st["x"]
    fl.inputs[1][:] = st["y"]
    fl.inputs[2][:] = rows[N - 1]
    fl.inputs[3][:] = p_law
    fl.eval()
    if fl.outputs[2][0] != 1.0:
        raise closure_failure(mech, t[N - 1], fl.inputs[1], "controller")
    wall = time.perf_counter() - wall0
    tau_last = fl.outputs[0].copy()
    Q = np.vstack([q_a, out["q"]])
    DQ = np.vstack([v_a, out["dq"]])
    QF = np.vstack([full, out["q_full"]])
    Y = np.vstack([out["y"], fl.inputs[1]])
    TC = np.vstack([out["tau_cmd"], tau_last])
    TA = np.vstack([out["tau"], last_applied(sim.plant, tau_last, st["held"], st["lag"], dt)])
    RES = np.concatenate([[0.0], out["residual"]])
    VRES = np.concatenate([[0.0], out["velocity_residual"]])
    logs = np.vstack([out["log"], fl.outputs[2]])
    controller.load_run(fl.outputs[1], logs, t)
    pose = np.vstack([sim.res.step.plant_pose(full, start["geometry"]), out["pose"]])
    return sim.result(controller, t, Q, DQ, QF, Y, TC, TA, RES, VRES, wall, pose=pose)
