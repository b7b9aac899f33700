"""prr-dyn export --controller: self-contained C of one controller sample,
compiled by the test and replayed against the recorded closed-loop run."""
from __future__ import annotations

import ctypes
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from prr_dyn import cli
from prr_dyn.control import deploy
from prr_dyn.symbolic.build import find_compiler

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def _csv(path):
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _load_exported(out, tmp_path, prefix):
    """The exported sources (not the harness) compiled into a shared library
    by this test, their two entry points through ctypes."""
    cc = find_compiler()
    srcs = [str(p) for p in sorted(out.glob("*.c")) if p.name != "harness.c"]
    lib = tmp_path / f"lib{prefix}.so"
    subprocess.run([cc[0], "-O1", "-shared", "-fPIC", "-o", str(lib), *srcs, "-lm"], check=True,
                   capture_output=True, timeout=600)
    so = ctypes.CDLL(str(lib))
    dp = ctypes.POINTER(ctypes.c_double)
    so[f"{prefix}_controller_init"].argtypes = [dp] * 5
    so[f"{prefix}_controller_step"].argtypes = [dp] * 7
    header = (out / f"{prefix}_controller.h").read_text()
    sizes = {k: int(v) for k, v in re.findall(rf"#define {prefix.upper()}_N(\w+) (\d+)", header)}
    return so, sizes


def _ptr(a):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def test_exported_as_controller_replays_the_recorded_run(tmp_path, capsys):
    """A-S (the estimator, three closure solves per sample) exported as C
    without heap allocation or CasADi runtime, compiled here and driven
    through its two entry points: from the recorded run's first reading its
    init gives the recorded reset state, and sample by sample its step
    gives the recorded forces (the compiled law in the simulator's closed
    loop, ch5-line, 120 samples). Tolerance 1e-10 of the largest force (and
    of each state entry, with a 1e-15 floor for entries that are round-off
    of 0): this library is built by the test with its own flags, which may
    round differently from the loop's library (a compiler that contracts
    a*b + c into a fused multiply-add in one build only); the estimator's
    solve has condition ≲ 1e3, so such a difference is ≲ 1e3·1e2 eps ≈ 2e-11
    (0 measured with the system compiler). The same comparison with one gain
    changed by 1e-6 relative fails, so the comparison is sharp enough to see
    a wrong parameter."""
    out = tmp_path / "as"
    assert cli.main(["export", "prr", "--controller", "as", "--out", str(out), "--samples", "120"]) == 0
    sources = [p.read_text() for p in out.glob("*.c")]
    assert not any(re.search(r"\b(malloc|calloc|realloc|free)\s*\(", s) for s in sources)
    assert not any("#include <casadi" in s for s in sources)
    header = (out / "prr_as_controller.h").read_text()
    for entry in ("theta 3x1", "Q 3x3 col-major", "Jp 3x3 col-major", "kr 3x3 col-major (N s/m",
                  "force_limit 3x1 (N | N m)"):
        assert entry in header, entry
    so, N = _load_exported(out, tmp_path, "prr_as")
    p = _csv(out / "params.csv")[0]
    x0 = _csv(out / "x0.csv")[0]
    qg = _csv(out / "q_guess.csv")[0]
    run = _csv(out / "run.csv")
    assert run.shape == (120, 2 * N["U"] + N["R"]) and p.size == N["P"] and x0.size == N["X"]
    names = (out / "params.csv").read_text().splitlines()[0].split(",")

    def replay(params):
        x = np.zeros(N["X"])
        y0, r0 = run[0, :N["U"]].copy(), run[0, N["U"]:N["U"] + N["R"]].copy()
        assert so.prr_as_controller_init(_ptr(y0), _ptr(r0), _ptr(params), _ptr(qg.copy()), _ptr(x)) == 0
        x_init = x.copy()
        taus = np.zeros((len(run), N["U"]))
        tau, xn, log = np.zeros(N["U"]), np.zeros(N["X"]), np.zeros(N["LOG"])
        for k, row in enumerate(run):
            y, r = row[:N["U"]].copy(), row[N["U"]:N["U"] + N["R"]].copy()
            assert so.prr_as_controller_step(_ptr(x), _ptr(y), _ptr(r), _ptr(params), _ptr(tau),
                                             _ptr(xn), _ptr(log)) == 0
            assert log[0] == 1.0                 # model_ok: every closure solve converged
            taus[k] = tau
            x[:] = xn
        return x_init, taus

    x_init, taus = replay(p.copy())
    recorded = run[:, N["U"] + N["R"]:]
    assert np.all(np.abs(x_init - x0) <= 1e-10 * np.abs(x0) + 1e-15)
    assert np.abs(taus - recorded).max() <= 1e-10 * np.abs(recorded).max()
    q = p.copy()
    q[names.index("kr[0]")] *= 1 + 1e-6
    _, off = replay(q)
    assert np.abs(off - recorded).max() > 1e-10 * np.abs(recorded).max()
    # the shipped harness agrees and fails on a run whose last force is off by 1e-9
    status, text = deploy.build_and_check(out)
    assert status == 0, text
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    lines = (bad / "run.csv").read_text().splitlines()
    cells = lines[50].split(",")
    cells[-1] = repr(float(cells[-1]) * (1 + 1e-9) + 1e-9)
    lines[50] = ",".join(cells)
    (bad / "run.csv").write_text("\n".join(lines) + "\n")
    r = subprocess.run([str(out / "harness"), str(bad)], capture_output=True, text=True)
    assert r.returncode == 1, r.stdout
    assert "worst_sample 49" in r.stdout


def test_export_unknown_controller_is_a_typed_error(tmp_path, capsys):
    assert cli.main(["export", "prr", "--controller", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "unknown controller 'nope'" in capsys.readouterr().err


#: A short P-R-R experiment file: the start of ch5-line's move (generic
#: Newton IK), with a controllers: entry for pid.
PRR_EXPERIMENT = """\
name: prr-export-short
title: the start of a short P-R-R move
model: prr
units: {length: mm, angle: deg}
coordinates: [x, y, rz]
vertices:
  - [0, 0, 44.33]
  - [5, 3, 45.03]
limits: {v_max: 0.261, a_max: 124}
duration: 0.05
controllers:
  pid: {bandwidth: 90}
"""


def _export(tmp_path, name, *extra):
    out = tmp_path / name
    status = cli.main(["export", "prr", "--controller", "pid", "--out", str(out), "--samples", "40", *extra])
    return status, out


def test_export_uses_the_experiment_files_options_and_set(tmp_path, capsys):
    """The exported law has the gains ``prr-dyn run FILE --controller pid
    [--set ...]`` uses: the file's controllers: entry (ω = 90 rad/s), then
    --set over it (ω = 150 rad/s). The pid rule K_p = 3 m̂ ω², K_i = m̂ ω³,
    K_d = 3 m̂ ω with m̂ fixed by the setup, so the ratios of the two exports'
    gains are (150/90)², (150/90)³, 150/90 to rounding (1e-12 relative;
    ignoring the file's entry would give the ratios of 150 to the default
    247.1 rad/s, ignoring --set 1). The file is given as a path; the
    harness replays the run through the C and passes (exit 0)."""
    exp = tmp_path / "prr-short.yaml"
    exp.write_text(PRR_EXPERIMENT)
    status, base = _export(tmp_path, "file", "--experiment", str(exp))
    assert status == 0
    status, tuned = _export(tmp_path, "set", "--experiment", str(exp), "--set", "bandwidth=150", "--check")
    assert status == 0, capsys.readouterr()
    text = capsys.readouterr().out
    assert "max_relative_error" in text and "options bandwidth=150" in text
    assert "options bandwidth=150" in (tuned / "README.md").read_text()
    names = (base / "params.csv").read_text().splitlines()[0].split(",")
    p0, p1 = _csv(base / "params.csv")[0], _csv(tuned / "params.csv")[0]

    def gain(p, k):
        return np.array([p[names.index(f"{k}[{i}]")] for i in range(3)])

    r = 150 / 90
    for k, power in (("kp", 2), ("ki", 3), ("kd", 1)):
        np.testing.assert_allclose(gain(p1, k) / gain(p0, k), r ** power, rtol=1e-12, err_msg=k)
    # every other parameter (dt, force limits) is the same
    other = [i for i, nm in enumerate(names) if not nm.startswith(("kp", "ki", "kd"))]
    np.testing.assert_array_equal(p0[other], p1[other])
    assert _csv(tuned / "run.csv").shape[0] == 40


@pytest.mark.parametrize("args, message", [
    (["--experiment", "no-such-experiment"], "InputValueError: unknown experiment 'no-such-experiment'"),
    (["--experiment", "stewart-6dof"], "InputValueError: experiment 'stewart-6dof' runs on model 'stewart'"),
    (["--experiment", "ch5-line", "--set", "no_such_gain=1"],
     "InputValueError: controller 'pid': unknown option(s) 'no_such_gain' (known: "),
    (["--set", "bandwidth"], "InputValueError: --set expects NAME=VALUE"),
])
def test_export_bad_experiment_or_option_is_exit_2_with_one_line(tmp_path, capsys, args, message):
    status, out = _export(tmp_path, "bad", *args)
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and err.startswith("prr-dyn: error: "), err
    assert message in err, err
    assert not out.exists()


@pytest.mark.skipif(os.environ.get("PRR_DYN_STEWART_EXPORT") != "1",
                    reason="about 4 min: set PRR_DYN_STEWART_EXPORT=1 (scripts/check_controller_export.py)")
def test_stewart_as_export_checks_by_name_and_path():
    """The done criterion on the Gough-Stewart platform: ``prr-dyn export
    stewart --controller as --experiment stewart-6dof --check`` exits 0,
    with the experiment named and given as a path."""
    import sys
    script = Path(__file__).resolve().parents[1] / "scripts" / "check_controller_export.py"
    r = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stdout + r.stderr
