"""Export: C code + header, .casadi files, the compiled library, the CLI.

Tests that need no C compiler (the export directory, the .casadi round
trip, the cache key, the VM fallback, the CLI) always run. Those that
compile (the in-process library, in the session's temporary cache of
conftest.py; the standalone main.c) skip, saying so, when no compiler
works (``build.find_compiler() is None``; e.g. ``CC=/nonexistent``).
"""
import subprocess

import casadi as ca
import numpy as np
import pytest

import prr_dyn
from prr_dyn import cli
from prr_dyn.model.properties import sample_states
from prr_dyn.symbolic import build, export, reduced

#: Compiled C (gcc -O0/-O1, no -ffast-math, x86-64 SSE2 without FMA contraction)
#: and the CasADi VM execute the same sequence of IEEE double operations; the
#: only source of difference is libm (sin/cos/atan2 of glibc vs the VM's,
#: which is the same libm), so agreement is to a few ulps at most.
RTOL = 1e-14


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """The five-bar's functions, their export directory and 30 states (no compiler)."""
    mech = prr_dyn.load("five_bar")
    mech.backend = "pinocchio"          # reference states, independent of CasADi
    F = reduced.reduced_functions(mech)
    out = tmp_path_factory.mktemp("export")
    paths = export.write_export(mech, out, funcs=F)
    states, _ = sample_states(mech, 30, seed=21)
    return mech, F, out, paths, states


@pytest.fixture(scope="module")
def compiled(setup, private_compile_cache):
    """(compiled library, its cache directory: the session's, so that the
    five-bar is compiled once per session); skips without a C compiler."""
    if build.find_compiler() is None:
        pytest.skip("no working C compiler ($CC or cc): the compiled library cannot be built")
    mech, F, *_ = setup
    cache = private_compile_cache
    lib = export.load_compiled(mech, funcs=F, cache=cache)
    assert lib.backend == "compiled"
    return lib, cache


def _inputs(mech, F, name, s, rng):
    n = mech.n
    return {"closure": (s.q_a, mech.neutral), "hcg": (s.q, s.v_a),
            "Y": (s.q, s.v_a, rng.normal(size=n)),
            "Y_slotine_li": (s.q, s.v_a, rng.normal(size=n), rng.normal(size=n)),
            "forward_dynamics": (s.q, s.v_a, rng.normal(size=n)),
            "inverse_dynamics": (s.q, s.v_a, rng.normal(size=n)),
            "Y_momentum": (s.q, s.v_a), "Y_momentum_bias": (s.q, s.v_a),
            "T": (s.q, s.v_a), "phi": (s.q,), "K": (s.q,)}[name]


def _rel(x, ref):
    x, ref = np.asarray(x, float).ravel(), np.asarray(ref, float).ravel()
    scale = np.linalg.norm(ref)
    return np.linalg.norm(x - ref) / scale if scale > 0 else np.linalg.norm(x)


def test_export_directory(setup):
    mech, F, out, paths, _ = setup
    umbrella = (out / "five_bar_dyn.h").read_text()
    readme = (out / "README.md").read_text()
    for name in F.names:
        assert (out / f"{name}.casadi").is_file()
        assert paths[f"c:{name}"] == out / f"five_bar_dyn_{name}.c" and paths[f"c:{name}"].is_file()
        assert f'#include "five_bar_dyn_{name}.h"' in umbrella
        assert f"five_bar_{name}(" in (out / f"five_bar_dyn_{name}.h").read_text()
        assert f"`five_bar_{name}`" in readme
    assert "Inertial parameter order" in readme and "motor_1" in readme


def test_compiled_equals_symbolic(setup, compiled):
    mech, F, _, _, states = setup
    lib, _ = compiled
    rng = np.random.default_rng(0)
    for name in F.names:
        sym, fast = getattr(F, name), lib.fast[name]
        worst = 0.0
        for s in states:
            args = _inputs(mech, F, name, s, rng)
            ref = sym.call(list(args))
            got = fast(*args)
            got = got if isinstance(got, list) else [got]
            worst = max(worst, *(_rel(g, r) for g, r in zip(got, ref, strict=True)))
            ext = lib.functions[name].call(list(args))    # casadi.external, ordinary call
            worst = max(worst, *(_rel(g, r) for g, r in zip(ext, ref, strict=True)))
        assert worst <= RTOL, (name, worst)


@pytest.mark.parametrize("backend", ["compiled", "vm"])
def test_fast_function_shapes(setup, backend, request, monkeypatch):
    """The fast call path on both backends (the VM needs no compiler)."""
    mech, F, _, _, states = setup
    if backend == "compiled":
        lib, _ = request.getfixturevalue("compiled")
    else:
        monkeypatch.setattr(build, "find_compiler", lambda: None)
        monkeypatch.setattr(build, "_warned_vm", True)          # the warning has its own test
        lib = export.load_compiled(mech, funcs=F)
    assert lib.backend == backend
    s = states[0]
    H, C, G = lib.hcg(s.q, s.v_a)
    assert H.shape == (mech.n, mech.n) and G.shape == (mech.n,)
    np.testing.assert_allclose(H, s.H, rtol=0, atol=1e-12 * np.abs(s.H).max())
    Y = lib.Y(s.q, s.v_a, np.zeros(mech.n))
    assert Y.shape == (mech.n, F.pi.size)
    with pytest.raises(prr_dyn.errors.InputValueError):
        lib.hcg(s.q)


def test_casadi_round_trip(setup):
    """.casadi files load to functions with the same names and the same
    values (serialization stores doubles exactly: bitwise equal)."""
    mech, F, out, _, states = setup
    rng = np.random.default_rng(1)
    for name in F.names:
        g = ca.Function.load(str(out / f"{name}.casadi"))
        f = getattr(F, name)
        assert g.name_in() == f.name_in() and g.name_out() == f.name_out()
        args = _inputs(mech, F, name, states[3], rng)
        for a, b in zip(g.call(list(args)), f.call(list(args)), strict=True):
            np.testing.assert_array_equal(np.array(a), np.array(b))


def test_cache_is_reused(setup, compiled, monkeypatch):
    mech, F, *_ = setup
    lib, cache = compiled
    mtime = lib.library.stat().st_mtime_ns
    calls = []
    real = build.compile_library
    monkeypatch.setattr(build, "compile_library", lambda *a, **k: calls.append(a) or real(*a, **k))
    again = export.load_compiled(mech, funcs=F, cache=cache)
    assert again.library == lib.library and again.library.stat().st_mtime_ns == mtime
    assert calls == []
    # no temporary of this library's build left (its own name: with pytest -n another
    # worker may be building another library, with its objects, in the same cache)
    assert not list(cache.glob(f".{lib.library.name}.*.tmp"))


def test_cache_key_covers_flags_compiler_and_identity(setup):
    """The key changes with each of its inputs (a compiler given by name and
    version: none needs to exist)."""
    mech = setup[0]
    cc = ("/usr/bin/cc", "cc (GCC) 12.2.0")
    ident = "five_bar:five_bar_dyn:fingerprint"
    k0 = build.cache_key(mech, ident, cc)
    assert build.cache_key(mech, ident, cc) == k0
    assert build.cache_key(mech, ident, cc, ("-O3", "-fPIC")) != k0           # a flags override
    assert build.cache_key(mech, ident, (cc[0], cc[1] + "x")) != k0           # another compiler
    assert build.cache_key(mech, ident + "2", cc) != k0                       # other sources
    assert build.cache_key(prr_dyn.load("prr"), ident, cc) != k0              # another model


def test_cache_dir_follows_the_environment(monkeypatch, tmp_path):
    from prr_dyn import cache
    monkeypatch.setenv("PRR_DYN_CACHE", str(tmp_path / "c"))
    assert cache.cache_dir() == tmp_path / "c"
    monkeypatch.delenv("PRR_DYN_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "x"))
    assert cache.cache_dir() == tmp_path / "x" / "prr_dyn"


def test_vm_fallback_warns_once(setup, monkeypatch):
    mech, F, *_ = setup
    monkeypatch.setattr(build, "find_compiler", lambda: None)
    monkeypatch.setattr(build, "_warned_vm", False)
    with pytest.warns(RuntimeWarning, match="virtual machine") as record:
        vm = export.load_compiled(mech, funcs=F)
        export.load_compiled(mech, funcs=F)
    assert len([w for w in record if issubclass(w.category, RuntimeWarning)]) == 1
    assert vm.backend == "vm"
    s = setup[4][0]
    H, _, _ = vm.hcg(s.q, s.v_a)
    np.testing.assert_allclose(H, s.H, rtol=0, atol=1e-12 * np.abs(s.H).max())


MAIN_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include "PREFIX_dyn.h"

typedef int (*eval_t)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef casadi_int (*count_t)(void);
typedef const casadi_int* (*sparsity_t)(casadi_int);
typedef int (*work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

/* CasADi sparsity: {nrow, ncol, 1} if dense, else {nrow, ncol, colind[ncol+1], row[nnz]} */
static casadi_int nnz(const casadi_int* sp) {
  return sp[2] == 1 ? sp[0] * sp[1] : sp[2 + sp[1]];
}

static int run(const char* name, eval_t f, count_t n_in, count_t n_out,
               sparsity_t sp_in, sparsity_t sp_out, work_t work) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i, j;
  if (work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 1;
  const casadi_real** arg = calloc(sz_arg, sizeof *arg);
  casadi_real** res = calloc(sz_res, sizeof *res);
  casadi_int* iw = calloc(sz_iw + 1, sizeof *iw);
  casadi_real* w = calloc(sz_w + 1, sizeof *w);
  for (i = 0; i < n_in(); ++i) {
    casadi_real* x = malloc((nnz(sp_in(i)) + 1) * sizeof *x);
    for (j = 0; j < nnz(sp_in(i)); ++j) if (scanf("%lf", &x[j]) != 1) return 2;
    arg[i] = x;
  }
  for (i = 0; i < n_out(); ++i) res[i] = malloc((nnz(sp_out(i)) + 1) * sizeof(casadi_real));
  if (f(arg, res, iw, w, 0)) return 3;
  printf("%s\n", name);
  for (i = 0; i < n_out(); ++i)
    for (j = 0; j < nnz(sp_out(i)); ++j) printf("%.17g\n", res[i][j]);
  return 0;
}

#define RUN(fn) if (run(#fn, PREFIX_##fn, PREFIX_##fn##_n_in, PREFIX_##fn##_n_out, \
  PREFIX_##fn##_sparsity_in, PREFIX_##fn##_sparsity_out, PREFIX_##fn##_work)) return 1;

int main(void) {
  RUN(closure) RUN(hcg) RUN(Y) RUN(Y_slotine_li) RUN(forward_dynamics)
  return 0;
}
"""


def test_standalone_c(setup, tmp_path):
    """gcc main.c <model>_dyn.c -lm, run without Python, compare with Python."""
    mech, F, out, _, states = setup
    cc = build.find_compiler()
    if cc is None:
        pytest.skip("no working C compiler ($CC or cc): main.c cannot be built")
    main = tmp_path / "main.c"
    main.write_text(MAIN_C.replace("PREFIX", "five_bar"))
    exe = tmp_path / "main"
    sources = sorted(str(p) for p in out.glob("five_bar_dyn_*.c"))
    assert len(sources) == len(F.names)
    subprocess.run([cc[0], "-O1", "-std=c99", f"-I{out}", str(main), *sources,
                    "-lm", "-o", str(exe)], check=True, capture_output=True)
    rng = np.random.default_rng(2)
    s = states[5]
    names = ["closure", "hcg", "Y", "Y_slotine_li", "forward_dynamics"]
    args = [_inputs(mech, F, n, s, rng) for n in names]
    stdin = "\n".join(f"{x:.17g}" for a in args for v in a for x in np.ravel(v, order="F"))
    r = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True)
    lines = r.stdout.split()
    pos = 0
    for name, a in zip(names, args, strict=True):
        assert lines[pos] == name
        pos += 1
        for ref in getattr(F, name).call(list(a)):
            ref = np.array(ref).ravel(order="F")
            got = np.array([float(x) for x in lines[pos:pos + ref.size]])
            pos += ref.size
            assert _rel(got, ref) <= RTOL, name


@pytest.mark.parametrize("model", ["five_bar", "prr"])
def test_cli_export(model, tmp_path, capsys):
    assert cli.main(["export", model, "--out", str(tmp_path / "x")]) == 0
    assert (tmp_path / "x" / f"{model}_dyn_hcg.c").is_file() and (tmp_path / "x" / f"{model}_dyn.h").is_file()
    assert (tmp_path / "x" / "hcg.casadi").is_file()
    assert "README.md" in capsys.readouterr().out


def test_cli_export_errors(tmp_path, capsys):
    assert cli.main(["export", str(tmp_path / "missing.urdf"), "--out", str(tmp_path / "y")]) == 2
    (tmp_path / "file").write_text("")
    assert cli.main(["export", "five_bar", "--out", str(tmp_path / "file")]) == 2
    err = capsys.readouterr().err
    assert "ModelFileError" in err and "InputValueError" in err
