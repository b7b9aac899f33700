"""Named mutations of prr-dyn and the tests that must catch them.

Run by hand, outside the test suite:

    python scripts/mutation_check.py            # every mutation
    python scripts/mutation_check.py --list     # names, files and catching tests
    python scripts/mutation_check.py --only sync-coupling-sign --only pid-kp-factor

Each mutation is one entry of :data:`MUTATIONS`: a name, a file of the
repository, an exact source snippet (it must occur exactly once in that
file), its replacement, and the pytest node ids that should catch it. The
check copies the repository's files (``git ls-files``: tracked and
untracked, not ignored) to a temporary directory, once; for each mutation
it edits the file *in that copy*, verifies that Python run in the copy
imports the copy's code (``PYTHONPATH`` = the copy, checked through the
mutated module's ``__file__`` and source), runs the listed tests there,
restores the file and verifies the restoration byte for byte. The working
tree is never written. Before any mutation, the union of the listed tests
is run once unmutated: a test that fails without a mutation catches
nothing.

A mutation is *caught* when pytest exits 1 (a test failed); exit 0 is
*missed*; any other outcome (a node id that does not exist, a collection
error, a timeout) is reported as such and counts as not caught. The
summary table is printed at the end; the exit status is 1 if any mutation
was not caught.

The tests run with one compile cache shared by all mutations
(``$PRR_DYN_TEST_CACHE``, read by ``tests/conftest.py``): a library's cache
name carries a hash of its generated source, so a mutated law or step
compiles its own library and an unmutated one is reused.

Adding a mutation is one entry of :data:`MUTATIONS`. The catching tests
must be behaviour or property tests (a physical property, a value derived
by hand or by a different computation), never the loop-equality tests of
``tests/test_compiled_laws.py``.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutation:
    name: str
    file: str            # path relative to the repository root
    snippet: str         # exact source text, occurring once in ``file``
    replacement: str
    tests: tuple         # pytest node ids (relative to the repository root)


LB = "tests/test_law_behaviour.py::"

#: The named mutations. Keep one entry per fault; layer or law in the name.
MUTATIONS = [
    # -- faults measured as uncaught on main ---------------------------------------------
    Mutation("sweep-variation-keyed-by-experiment", "prr_dyn/sweep/keys.py",
             'stable_hash({"variation": [self.plant, self.replicate]})',
             'stable_hash({"variation": [self.plant, self.replicate, self.experiment]})',
             ("tests/test_sweep.py::test_plant_variation_is_shared_across_experiments_and_controllers",)),
    Mutation("encoder-floor-not-nearest", "prr_dyn/symbolic/step.py",
             "Res * ca.floor(raw / ca.fmax(Res, 1e-300) + 0.5)",
             "Res * ca.floor(raw / ca.fmax(Res, 1e-300))",
             (LB + "test_encoder_reads_the_nearest_count",)),
    Mutation("experiment-file-degrees-inverted", "prr_dyn/simulation/experiment_file.py",
             '"deg": np.pi / 180', '"deg": 180 / np.pi',
             ("tests/test_experiment_files.py::test_angles_in_degrees_are_converted_to_radians",)),
    Mutation("sync-coupling-sign", "control/laws/sync.py",
             "eps = de + E", "eps = de - E",
             (LB + "test_sync_coupling_of_a_disturbed_joint",)),
    # -- one fault per control law: coupling sign and factor, gain, update ---------------
    Mutation("sync-coupling-factor", "control/laws/sync.py",
             "E = ca.mtimes(M, dq) / ca.fmax(norm, zeta)", "E = 2 * ca.mtimes(M, dq) / ca.fmax(norm, zeta)",
             (LB + "test_sync_coupling_of_a_disturbed_joint",)),
    Mutation("sync-gain-ke", "control/laws/sync.py",
             '- ca.mtimes(p["ke"], err["estar"])', '- 2 * ca.mtimes(p["ke"], err["estar"])',
             (LB + "test_sync_coupling_of_a_disturbed_joint",)),
    Mutation("sync-estar-update", "control/laws/sync.py",
             'return {"estar_prev": err["estar"], "destar": err["destar"]}',
             'return {"estar_prev": err["estar"] * 0, "destar": err["destar"]}',
             ("tests/test_synchronized.py::test_lyapunov_313_non_increasing_gamma_zero",)),
    Mutation("pid-kp-factor", "control/laws/pid.py",
             'tau = p["kp"] * e + p["ki"]', 'tau = 2 * p["kp"] * e + p["ki"]',
             (LB + "test_pid_proportional_gain_balances_gravity",)),
    Mutation("pid-integral-update", "control/laws/pid.py",
             'x["integral"] + e_int * p["dt"]', 'x["integral"] - e_int * p["dt"]',
             (LB + "test_pid_integral_removes_constant_disturbance",)),
    Mutation("pid-kd-sign", "control/laws/pid.py",
             '+ p["kd"] * de\n', '- p["kd"] * de\n',
             (LB + "test_pid_integral_removes_constant_disturbance",)),
    Mutation("ct-kp-factor", "control/laws/pid.py",
             'v = ff + p["kd"] * de + p["kp"] * e', 'v = ff + p["kd"] * de + 2 * p["kp"] * e',
             (LB + "test_ct_regulates_as_its_linear_loop",)),
    Mutation("ct-feedforward-dropped", "control/laws/pid.py",
             'ff = r["ddq_hold"] if ctrl.feedforward == "hold" else r["ddq"]',
             'ff = 0 * r["ddq_hold"]',
             (LB + "test_ct_tracks_to_the_zero_order_hold_floor",)),
    Mutation("ct-kd-sign", "control/laws/pid.py",
             'v = ff + p["kd"] * de + p["kp"] * e', 'v = ff - p["kd"] * de + p["kp"] * e',
             (LB + "test_ct_regulates_as_its_linear_loop",)),
    Mutation("as-update-gain-doubled", "control/laws/adaptive.py",
             'b = b - dt * ca.mtimes(Ysc.T, r)', 'b = b - 2 * dt * ca.mtimes(Ysc.T, r)',
             (LB + "test_estimator_tracking_update_is_the_gradient_step",)),
    Mutation("as-prediction-gain-doubled", "control/laws/adaptive.py",
             "b = ca.mtimes(Qp, ths) + dt * ca.mtimes(WR, rhs)",
             "b = ca.mtimes(Qp, ths) + 2 * dt * ca.mtimes(WR, rhs)",
             (LB + "test_estimator_prediction_update_descends_its_error_gradient",)),
    Mutation("as-tracking-residual-sign", "control/laws/adaptive.py",
             'theta, Q, lam_f, Ya, err["r"], W', 'theta, Q, lam_f, Ya, -err["r"], W',
             (LB + "test_first_estimator_update_of_a_run_is_the_tracking_gradient_step",)),
    Mutation("as-regressor-factor", "control/laws/adaptive.py",
             'tau = ca.mtimes(Y, theta) + fixed + feedback(err, p)',
             'tau = 2 * ca.mtimes(Y, theta) + fixed + feedback(err, p)',
             ("tests/test_adaptive.py::test_lyapunov_512_non_increasing_gamma_zero",)),
    Mutation("adaptive-forgetting-sign", "control/laws/adaptive.py",
             "Qp = ca.exp(-lam * dt) * Q", "Qp = ca.exp(lam * dt) * Q",
             (LB + "test_estimator_prediction_update_descends_its_error_gradient",)),
    Mutation("cs-feedthrough-sign", "control/laws/cs.py",
             "v = ca.mtimes(C, x) + ca.mtimes(D, u)", "v = ca.mtimes(C, x) - ca.mtimes(D, u)",
             (LB + "test_cs_realization_and_outer_loop",)),
    Mutation("cs-state-update", "control/laws/cs.py",
             "xn = ca.mtimes(A, x) + ca.mtimes(B, u)", "xn = ca.mtimes(A, x) + 2 * ca.mtimes(B, u)",
             (LB + "test_cs_realization_and_outer_loop",)),
    Mutation("cs-error-sign", "control/laws/cs.py",
             'yy = ca.vertcat(y - r["q"], -de)', 'yy = ca.vertcat(r["q"] - y, -de)',
             (LB + "test_cs_realization_and_outer_loop",)),
    # -- one fault per layer ----------------------------------------------------------
    Mutation("model-coriolis-drops-Tdot", "prr_dyn/model/state.py",
             "self.C = self.T.T @ (self.M @ self.Tdot + self.C_tree @ self.T)",
             "self.C = self.T.T @ (self.C_tree @ self.T)",
             ("tests/test_symbolic_reduced.py::test_hcg",)),
    Mutation("identification-mass-set-scale", "prr_dyn/identification/parameters.py",
             "unit = body.toDynamicParameters() / body.mass if",
             "unit = 2 * body.toDynamicParameters() / body.mass if",
             ("tests/test_parameters.py::test_exact_recovery_mass_set_with_payload",)),
    Mutation("symbolic-gravity-sign", "prr_dyn/symbolic/tree.py",
             "acc = [(-g_lin, -g_ang)]", "acc = [(g_lin, -g_ang)]",
             ("tests/test_symbolic_tree.py::test_gravity",)),
    Mutation("simulation-hold-acceleration-sign", "prr_dyn/reference/trajectory.py",
             "h[:-1] = np.diff(self.dq, axis=0) / self.dt", "h[:-1] = -np.diff(self.dq, axis=0) / self.dt",
             (LB + "test_ct_tracks_to_the_zero_order_hold_floor",)),
    Mutation("sweep-noise-seed-keyed-by-controller", "prr_dyn/sweep/keys.py",
             '{"noise": [self.experiment, self.payload, self.replicate,',
             '{"noise": [self.experiment, self.payload, self.replicate, self.controller,',
             ("tests/test_sweep.py::test_seed_derives_from_the_key_not_the_order",)),
    Mutation("thesis-jacobian-moment-sign", "prr_dyn/thesis/prr.py",
             "r[:, 0] * b[:, 1] - r[:, 1] * b[:, 0]", "r[:, 0] * b[:, 1] + r[:, 1] * b[:, 0]",
             ("tests/test_prr.py::test_jacobian_p_against_finite_differences",)),
    Mutation("interop-mjcf-centre-of-mass-sign", "prr_dyn/interop/mjcf.py",
             'pos=_fmt(inertia.lever), mass=_fmt(inertia.mass)', 'pos=_fmt(-inertia.lever), mass=_fmt(inertia.mass)',
             ("tests/test_mjcf.py::test_mass_matrix_and_gravity_equal_pinocchio_at_keyframe",)),
    Mutation("cli-bad-input-exit-code", "prr_dyn/cli.py",
             '{one_line(exc)}", file=sys.stderr)\n        return EXIT_BAD_INPUT\n    except OSError',
             '{one_line(exc)}", file=sys.stderr)\n        return EXIT_CHECK_FAILED\n    except OSError',
             ("tests/test_baselines.py::test_cli_bad_input_exit_2",)),
]


def _module_of(file: str) -> str:
    parts = list(Path(file).with_suffix("").parts)
    if parts[0] == "control":
        parts = ["prr_dyn"] + parts
    if parts[0] == "urdf":
        parts = ["prr_dyn"] + parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _tracked_files() -> list:
    out = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
                         cwd=ROOT, capture_output=True, check=True).stdout.decode()
    return [f for f in out.split("\0") if f and (ROOT / f).is_file()]


def make_copy(dest: Path) -> None:
    """The repository's files under ``dest``, with ``prr_dyn/control`` and
    ``prr_dyn/urdf`` linked to ``control/`` and ``urdf/`` (the package-dir
    mapping of pyproject.toml, which the editable install resolves to the
    working tree: in the copy the path finder must find them first)."""
    for f in _tracked_files():
        target = dest / f
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, target)
    for pkg in ("control", "urdf"):
        link = dest / "prr_dyn" / pkg
        if link.exists():
            raise SystemExit(f"{link} exists in the copy: cannot map prr_dyn.{pkg}")
        link.symlink_to(Path("..") / pkg, target_is_directory=True)


def env_for(copy: Path, cache: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(copy) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env["PRR_DYN_TEST_CACHE"] = str(cache)
    env.pop("PYTEST_ADDOPTS", None)
    return env


def verify_import(copy: Path, env: dict, m: Mutation | None) -> None:
    """Python started in the copy imports the copy's package (and, under a
    mutation, the mutated source): else the check would test the working tree."""
    modules = ["prr_dyn", "prr_dyn.control", "prr_dyn.urdf"] + ([_module_of(m.file)] if m else [])
    code = ("import importlib, inspect, sys\n"
            f"for name in {modules!r}:\n"
            "    mod = importlib.import_module(name)\n"
            "    print(name, mod.__file__)\n")
    if m is not None:
        code += (f"mod = importlib.import_module({_module_of(m.file)!r})\n"
                 f"assert {m.replacement!r} in inspect.getsource(mod), 'mutation not in imported source'\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=copy, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"import check failed in the copy:\n{r.stdout}{r.stderr}")
    for line in r.stdout.splitlines():
        name, path = line.split(" ", 1)
        if not Path(path).resolve().is_relative_to(copy.resolve()):
            raise SystemExit(f"{name} imported from {path}, not from the copy {copy}")


def run_tests(copy: Path, env: dict, tests, timeout: float):
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-n", "0", "-p", "no:cacheprovider", *tests]  # serial: few tests
    t0 = time.monotonic()
    try:
        r = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.monotonic() - t0, ""
    return r.returncode, time.monotonic() - t0, r.stdout[-3000:] + r.stderr[-2000:]


def check_snippets(mutations) -> None:
    for m in mutations:
        text = (ROOT / m.file).read_text()
        count = text.count(m.snippet) if m.snippet else 0
        if count != 1:
            raise SystemExit(f"mutation {m.name}: snippet occurs {count} times in {m.file} (needs 1)")
        if not m.tests:
            raise SystemExit(f"mutation {m.name}: no catching tests listed")
    names = [m.name for m in mutations]
    if len(set(names)) != len(names):
        raise SystemExit("mutation names must be unique")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", action="append", metavar="NAME", help="run only this mutation (repeatable)")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--timeout", type=float, default=1200.0, help="seconds per pytest run (default 1200)")
    ap.add_argument("--verbose", action="store_true", help="print pytest's output tail for each run")
    args = ap.parse_args(argv)
    chosen = MUTATIONS
    if args.only:
        known = {m.name: m for m in MUTATIONS}
        unknown = [n for n in args.only if n not in known]
        if unknown:
            print(f"unknown mutation(s): {', '.join(unknown)} (see --list)", file=sys.stderr)
            return 2
        chosen = [known[n] for n in args.only]
    if args.list:
        for m in chosen:
            print(f"{m.name}\n    {m.file}: {m.snippet!r} -> {m.replacement!r}")
            for t in m.tests:
                print(f"    catches: {t}")
        return 0
    check_snippets(chosen)
    t_start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="prr_dyn_mutation_") as tmp:
        copy, cache = Path(tmp) / "repo", Path(tmp) / "cache"
        cache.mkdir()
        make_copy(copy)
        env = env_for(copy, cache)
        verify_import(copy, env, None)
        union = sorted({t for m in chosen for t in m.tests})
        print(f"baseline: {len(union)} test node(s) unmutated ...", flush=True)
        rc, secs, out = run_tests(copy, env, union, args.timeout)
        if rc != 0:
            print(out)
            print(f"baseline failed (pytest exit {rc}): fix the tests before checking mutations",
                  file=sys.stderr)
            return 2
        print(f"baseline passed in {secs:.0f} s", flush=True)
        rows = []
        for m in chosen:
            path = copy / m.file
            original = path.read_bytes()
            try:
                text = original.decode()
                path.write_text(text.replace(m.snippet, m.replacement, 1))
                verify_import(copy, env, m)
                rc, secs, out = run_tests(copy, env, m.tests, args.timeout)
            finally:
                path.write_bytes(original)
                if path.read_bytes() != original:
                    raise SystemExit(f"{m.file} was not restored in the copy")
            status = {0: "MISSED", 1: "caught"}.get(rc, f"error ({rc})")
            rows.append((m.name, status, secs))
            print(f"{status:>10}  {secs:6.1f} s  {m.name}", flush=True)
            if args.verbose or status != "caught":
                print(out)
    total = time.monotonic() - t_start
    width = max(len(r[0]) for r in rows)
    print(f"\n| {'mutation':<{width}} | result | s |\n|{'-' * (width + 2)}|--------|---|")
    for name, status, secs in rows:
        print(f"| {name:<{width}} | {status} | {secs:.0f} |")
    caught = sum(r[1] == "caught" for r in rows)
    print(f"\n{caught} of {len(rows)} mutations caught; {total:.0f} s in all")
    return 0 if caught == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
