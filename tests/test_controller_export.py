"""prr-dyn export --controller: self-contained C of one controller sample,
compiled by the test and replayed against the recorded closed-loop run."""
from __future__ import annotations

import ctypes
import re
import shutil
import subprocess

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
    gives the recorded forces (the simulator's closed loop, 120 samples).
    Tolerance 1e-10 of the largest force (and of each state entry, with a
    1e-15 floor for entries that are round-off of 0): the C evaluates the
    expressions of the law that made the run in another order (the compiler's,
    CasADi's symbolic 3×3 solves against the compiled library's); the
    estimator's solve has condition ≲ 1e3, so the difference is ≲ 1e3·1e2
    eps ≈ 2e-11. The same comparison with one gain changed by 1e-6 relative
    fails, so the comparison is sharp enough to see a wrong parameter."""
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
