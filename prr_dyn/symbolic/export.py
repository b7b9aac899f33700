"""Export of the symbolic model: C code, ``.casadi`` files, a compiled library.

* :func:`write_export` (``prr-dyn export [MODEL] --out DIR``) writes, for a
  mechanism, one C source and header holding every function of
  :class:`~prr_dyn.symbolic.reduced.ReducedFunctions` (C names
  ``<model>_<function>``, CasADi's calling convention), one serialized
  ``<function>.casadi`` file per function (``casadi.Function.load``), and a
  README listing inputs, outputs, units and the parameter order.
* :func:`load_library` builds functions into a shared library, once, in the
  cache (:mod:`prr_dyn.cache`: ``$PRR_DYN_CACHE``, else
  ``$XDG_CACHE_HOME/prr_dyn``, else ``~/.cache/prr_dyn``) under a key hashing
  the model description, the CasADi version, the compiler (path and
  ``--version``), its flags and the sources that derive the functions
  (:func:`prr_dyn.cache.source_fingerprint`), so a warm cache is loaded with
  ``casadi.external`` without deriving anything; the library is written to a
  temporary name and renamed (atomic on POSIX), so concurrent processes never
  load a half-written file. Without a working C compiler it falls back to
  CasADi's virtual machine (the SX functions) with a :class:`RuntimeWarning`.
  :func:`load_compiled` is it for the functions above;
  :mod:`prr_dyn.symbolic.step` and :mod:`prr_dyn.symbolic.queries` use it too.
* :class:`FastFunction` is the fast call path: ``Function.buffer()`` with
  input and output numpy arrays bound once (no argument conversion per call):
  ``f.eval()`` after writing ``f.inputs`` costs 0.2-0.8 µs for the built-in
  mechanisms; ``f.call(*args)`` adds ~0.2 µs per input for the copy
  (``scripts/bench_export.py``).

Storage: every input and output is dense, column-major (Fortran order), as
in CasADi; SI units (m, rad, s, kg, N, N m).
"""
from __future__ import annotations


import hashlib
import os
import re
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin

from prr_dyn import cache as _cache
from prr_dyn.cache import cache_dir
from prr_dyn.errors import InputValueError, PrrDynError
from prr_dyn.model.mechanism import is_revolute

from . import reduced
from .tree import N_PI

__all__ = ["FastFunction", "Compiled", "write_export", "load_compiled", "c_prefix",
           "find_compiler", "cache_dir", "CFLAGS", "add_subparser"]

#: Compiler flags of the in-process library. No -ffast-math (it would
#: reorder float operations and break agreement with the VM to round-off);
#: -O2 rather than -O3: same speed on this code, shorter compile.
CFLAGS = ("-O2", "-fPIC", "-shared")

_warned_vm = False


# --------------------------------------------------------------------------
# names and sources
# --------------------------------------------------------------------------

def c_prefix(mech) -> str:
    """A C identifier prefix from the mechanism's name: ``five_bar`` → ``five_bar``."""
    s = re.sub(r"[^0-9a-zA-Z_]", "_", str(mech.name))
    return s if re.match(r"[A-Za-z_]", s) else f"m_{s}"


def _renamed(f: ca.Function, name: str) -> ca.Function:
    """``f`` under another name (SX: same graph, inlined; MX: a call of ``f``)."""
    args = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    return ca.Function(name, args, f.call(args), f.name_in(), f.name_out())


def prefixed_functions(funcs: reduced.ReducedFunctions, prefix: str) -> dict:
    """function name → the function renamed ``<prefix>_<name>``."""
    return {k: _renamed(f, f"{prefix}_{k}") for k, f in funcs.functions().items()}


def generate_c(functions: dict, directory: Path, basename: str) -> tuple[Path, Path]:
    """Write ``<basename>.c`` and ``<basename>.h`` with every function."""
    directory.mkdir(parents=True, exist_ok=True)
    cg = ca.CodeGenerator(basename, {"with_header": True})
    for f in functions.values():
        cg.add(f)
    cg.generate(str(directory) + os.sep)
    return directory / f"{basename}.c", directory / f"{basename}.h"


def _coordinate_table(mech) -> list[tuple[int, str, str, str]]:
    model = mech.model
    rows = []
    for j in range(1, model.njoints):
        kind = "rad" if is_revolute(model, j) else "m"
        k = model.idx_vs[j]
        role = "actuated" if k in mech.idx_a else "passive"
        rows.append((k, model.names[j], kind, role))
    return sorted(rows)


def _units(mech) -> dict:
    coords = _coordinate_table(mech)
    u_a = [next(u for k, _, u, _ in coords if k == i) for i in mech.idx_a]
    return {"q": "m | rad per coordinate (table above)", "q_a": ", ".join(u_a),
            "q_guess": "as q", "dq_a": ", ".join(f"{u}/s" for u in u_a),
            "ddq_a": ", ".join(f"{u}/s^2" for u in u_a), "u": ", ".join(f"{u}/s" for u in u_a),
            "du": ", ".join(f"{u}/s^2" for u in u_a),
            "tau_a": ", ".join("N" if u == "m" else "N m" for u in u_a),
            "H": "kg | kg m | kg m^2", "C": "kg/s | kg m/s | kg m^2/s", "G": "N | N m",
            "T": "1 | m/rad | rad/m", "Tdot": "T per s", "Y": "tau_a per unit of pi (below)",
            "phi": "m (point rows), rad (rotation rows)", "K": "1 | m/rad",
            "residual": "m | rad", "converged": "1 if max|residual| <= tolerance else 0"}


def readme_text(mech, funcs: reduced.ReducedFunctions, prefix: str, basename: str) -> str:
    """The README of an export directory."""
    import casadi
    units = _units(mech)
    model = mech.model
    lines = [f"# prr-dyn export of `{mech.name}`", "",
             f"Generated by prr-dyn with CasADi {casadi.__version__}. Sources: `{basename}.c`, "
             f"`{basename}.h` (every function below, C name `{prefix}_<name>`); "
             "`<name>.casadi` (load with `casadi.Function.load`).", "",
             "Calling convention (CasADi): `int f(const casadi_real** arg, casadi_real** res, "
             "casadi_int* iw, casadi_real* w, int mem)`; size the work arrays with "
             "`f_work(&sz_arg, &sz_res, &sz_iw, &sz_w)`. Every input and output is a dense "
             "matrix stored column-major. Returns 0 on success.", "",
             "Inputs `q` are full tree configurations that satisfy the loop closure "
             "(the output `q` of `closure`), except for `phi`, `K` and `closure` itself. "
             "Reduced quantities are in actuated coordinates (thesis ch. 2, (2.7)-(2.9)).", "",
             "## Coordinates (order of q; nq = nv = %d)" % model.nv, "",
             "| index | joint | unit | role |", "|---|---|---|---|"]
    lines += [f"| {k} | {name} | {u} | {role} |" for k, name, u, role in _coordinate_table(mech)]
    lines += ["", f"Actuated coordinates (order of q_a, dq_a, tau_a, rows of H): "
              f"{', '.join(mech.actuated_joints)} = q[{', '.join(map(str, mech.idx_a))}].", "",
              f"Closure rows kept (non-zero rows of K, used by the solves): {list(map(int, funcs.rows))}; "
              f"closure tolerance {funcs.tolerance:g} m; Newton iterations unrolled: "
              f"{reduced.NEWTON_ITERATIONS}.", "", "## Functions", "",
              "| name | inputs (shape) | outputs (shape) |", "|---|---|---|"]
    for name, f in funcs.functions().items():
        ins = ", ".join(f"{f.name_in(i)} {f.size1_in(i)}x{f.size2_in(i)}" for i in range(f.n_in()))
        outs = ", ".join(f"{f.name_out(i)} {f.size1_out(i)}x{f.size2_out(i)}" for i in range(f.n_out()))
        lines.append(f"| `{prefix}_{name}` | {ins} | {outs} |")
    lines += ["", "Meaning: `hcg`: H (2.8), C (2.9), G (2.7) with the model's own inertial "
              "parameters; `Y`: Y pi = H ddq_a + C dq_a + G; `Y_slotine_li`: Y pi = H du + "
              "C(q, dq_a) u + G (used by the adaptive law (5.7)); `inverse_dynamics`: tau_a; "
              "`forward_dynamics`: ddq_a = H^-1 (tau_a - C dq_a - G); `Y_momentum`: Y pi = H dq_a; "
              "`Y_momentum_bias`: Y pi = G - C^T dq_a (tau = d/dt(H dq_a) - C^T dq_a + G: the "
              "filtered regressor of the composite adaptive law needs no acceleration); `T`: dq = T dq_a and its "
              "time derivative; `phi`, `K`: closure residual and its Jacobian (all rows); "
              "`closure`: q with q[actuated] = q_a and phi(q) = 0, by Newton from q_guess.", "",
              "## Units", "", "| symbol | unit |", "|---|---|"]
    lines += [f"| {k} | {v.replace(' | ', ' or ')} |" for k, v in units.items()]
    lines += ["", f"## Inertial parameter order (pi, {funcs.pi.size} entries = 10 per body)", "",
              "Per body (in its joint frame; inertia about the joint-frame origin): "
              "m [kg], m c_x, m c_y, m c_z [kg m], I_xx, I_xy, I_yy, I_xz, I_yz, I_zz [kg m^2] "
              "(Pinocchio's `Inertia.toDynamicParameters()`). Columns of Y follow this order.", "",
              "| columns | joint | body (links) | model's pi |", "|---|---|---|---|"]
    for j in range(1, model.njoints):
        lo = N_PI * (j - 1)
        vals = " ".join(f"{x:.6g}" for x in funcs.pi[lo:lo + N_PI])
        links = ", ".join(f.name for f in model.frames
                          if f.type == pin.FrameType.BODY and f.parentJoint == j)
        lines.append(f"| {lo}..{lo + N_PI - 1} | {model.names[j]} | {links} | {vals} |")
    return "\n".join(lines) + "\n"


def write_export(mech, out_dir, *, funcs: reduced.ReducedFunctions | None = None,
                 compile: bool = False, progress: bool = False) -> dict:
    """Write C sources + header, ``.casadi`` files and README.md into
    ``out_dir``; with ``compile`` also ``lib<basename>.so``. Returns
    {kind: path}. ``progress``: a bar over the steps (symbolic build, C code,
    one ``.casadi`` file per function, compilation) on stderr, shown on a
    terminal once the export has taken a second (:func:`prr_dyn.progress.bar`)."""
    from prr_dyn.progress import bar as progress_bar
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputValueError(f"--out {out}: exists and is not a directory")
    n_steps = 2 + len(reduced.ReducedFunctions.names) + bool(compile)
    with progress_bar(n_steps, f"export {mech.name}", enabled=progress, delay=1.0, unit="step") as bar:
        return _write_export(mech, out, funcs, compile, bar)


def _write_export(mech, out: Path, funcs, compile: bool, bar) -> dict:
    bar.set_postfix_str("symbolic model", refresh=False)
    funcs = funcs or reduced.reduced_functions(mech)
    bar.update(1)
    prefix = c_prefix(mech)
    basename = f"{prefix}_dyn"
    try:
        out.mkdir(parents=True, exist_ok=True)
        fns = prefixed_functions(funcs, prefix)
        bar.set_postfix_str("C code", refresh=False)
        c_path, h_path = generate_c(fns, out, basename)
        bar.update(1)
        paths = {"c": c_path, "h": h_path}
        for name, f in funcs.functions().items():
            p = out / f"{name}.casadi"
            bar.set_postfix_str(p.name, refresh=False)
            f.save(str(p))
            bar.update(1)
            paths[f"casadi:{name}"] = p
        (out / "README.md").write_text(readme_text(mech, funcs, prefix, basename))
        paths["readme"] = out / "README.md"
    except OSError as exc:
        raise PrrDynError(f"cannot write the export into {out}: {exc.strerror or exc}") from None
    if compile:
        cc = find_compiler()
        if cc is None:
            raise PrrDynError("--compile: no C compiler found (set $CC)")
        bar.set_postfix_str("compiling", refresh=False)
        paths["so"] = _compile(c_path, out / f"lib{basename}.so", cc)
        bar.update(1)
    return paths


# --------------------------------------------------------------------------
# compiler, cache, compiled library
# --------------------------------------------------------------------------

def find_compiler() -> tuple[str, str] | None:
    """(path, first line of ``--version``) of ``$CC`` (default ``cc``), or
    None if there is none that runs."""
    cc = shutil.which(os.environ.get("CC", "cc") or "cc")
    if cc is None:
        return None
    try:
        r = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    if r.returncode != 0:
        return None
    return cc, (r.stdout.splitlines() or [""])[0]


def cache_key(mech, source: bytes, compiler: tuple[str, str], flags=CFLAGS) -> str:
    """Key of a compiled library: model description, CasADi version,
    compiler, flags and ``source`` (what identifies the generated code)."""
    return _cache.key(model=_cache.model_hash(mech), casadi=ca.__version__, compiler=list(compiler),
                      flags=list(flags), source=hashlib.sha256(source).hexdigest())


def _compile(c_path: Path, so_path: Path, compiler: tuple[str, str], flags=CFLAGS) -> Path:
    """Compile to a temporary file beside ``so_path``, then rename (atomic)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{so_path.name}.", suffix=".tmp", dir=so_path.parent)
    os.close(fd)
    try:
        r = subprocess.run([compiler[0], *flags, str(c_path), "-o", tmp, "-lm"],
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            raise PrrDynError(f"{compiler[0]} failed on {c_path}: {r.stderr.strip()[:2000]}")
        os.replace(tmp, so_path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return so_path


class FastFunction:
    """Fast call path of a ``casadi.Function`` through ``Function.buffer()``.

    ``inputs[i]`` / ``outputs[i]`` are flat float arrays bound to the
    buffer once (dense, column-major). Fastest: write into ``inputs`` and
    call :meth:`eval`. ``f(*args)`` copies the arguments in, evaluates and
    returns the outputs as views shaped like CasADi's (reused: the next call
    overwrites them; copy to keep).
    """

    def __init__(self, f: ca.Function):
        self.function = f
        self.name = f.name()
        self._buf, self._eval = f.buffer()
        self.inputs = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self.outputs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i, a in enumerate(self.inputs):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self.outputs):
            self._buf.set_res(i, memoryview(a))
        self.views = [a.reshape(f.size_out(i), order="F") if f.size2_out(i) > 1 else a
                      for i, a in enumerate(self.outputs)]
        self._single = len(self.views) == 1

        #: the checked call without the method dispatch of ``__call__``
        self.call = self._make_call()

    def eval(self) -> None:
        """Evaluate with whatever ``inputs`` hold; results in ``outputs`` / ``views``."""
        self._eval()

    def __call__(self, *args):
        """Copy ``args`` into the inputs, evaluate, return the output view(s).

        Shapes are checked (:class:`InputValueError`); values are not (no
        NaN/inf check on this path)."""
        return self.call(*args)

    def _bad(self, args, exc):
        shapes = [np.shape(a) for a in args]
        sizes = [a.size for a in self.inputs]
        return InputValueError(f"{self.name}: expected inputs {self.function.name_in()} with "
                               f"{sizes} entries, got {len(args)} of shapes {shapes} ({exc})")

    def _make_call(self):
        # one closure per arity: ~0.2 µs per input instead of a Python loop
        ins, ev, bad = self.inputs, self._eval, self._bad
        out = self.views[0] if self._single else self.views
        if len(ins) == 1:
            (i0,) = ins

            def call(*args):
                try:
                    (a0,) = args
                    i0[:] = a0
                except (ValueError, TypeError) as exc:
                    raise bad(args, exc) from None
                ev()
                return out
        elif len(ins) == 2:
            i0, i1 = ins

            def call(*args):
                try:
                    a0, a1 = args
                    i0[:] = a0
                    i1[:] = a1
                except (ValueError, TypeError) as exc:
                    raise bad(args, exc) from None
                ev()
                return out
        elif len(ins) == 3:
            i0, i1, i2 = ins

            def call(*args):
                try:
                    a0, a1, a2 = args
                    i0[:] = a0
                    i1[:] = a1
                    i2[:] = a2
                except (ValueError, TypeError) as exc:
                    raise bad(args, exc) from None
                ev()
                return out
        else:
            def call(*args):
                try:
                    if len(args) != len(ins):
                        raise TypeError(f"{len(args)} arguments")
                    for dst, src in zip(ins, args):
                        dst[:] = src
                except (ValueError, TypeError) as exc:
                    raise bad(args, exc) from None
                ev()
                return out
        return call


class Compiled:
    """The model's functions, compiled (``backend == "compiled"``) or on the
    CasADi VM (``backend == "vm"``): ``functions[name]`` is a
    ``casadi.Function``, ``fast[name]`` its :class:`FastFunction`; attribute
    access ``c.hcg`` gives the FastFunction."""

    def __init__(self, functions: dict, backend: str, library: Path | None,
                 funcs: reduced.ReducedFunctions):
        self.functions = functions
        self.backend = backend
        self.library = library
        self.symbolic = funcs
        self.fast = {k: FastFunction(f) for k, f in functions.items()}

    def __getattr__(self, name):
        fast = self.__dict__.get("fast", {})
        if name in fast:
            return fast[name]
        raise AttributeError(name)


def load_library(mech, prefix: str, names, build, *, cache: str | Path | None = None,
                 flags=CFLAGS):
    """Functions ``names`` of ``mech`` compiled into ``<prefix>_<key>.so`` in the
    cache (see the module docstring), as ``(functions, backend, library,
    problem)``.

    ``build()`` returns {name: casadi.Function} and is called only when the
    library is not cached (or cannot be built): with a warm cache the library
    is loaded by ``casadi.external`` without deriving anything. The key hashes
    the model description, CasADi, the compiler, ``flags``, ``prefix`` and
    :func:`prr_dyn.cache.source_fingerprint`. Without a working compiler, or if building
    fails, ``backend`` is "vm" (the functions ``build()`` returns, on CasADi's
    virtual machine) and ``problem`` says why; the caller warns.
    """
    cc = find_compiler()
    problem = None if cc else "no C compiler found (set $CC)"
    if cc:
        directory = Path(cache) if cache is not None else cache_dir()
        try:
            key = cache_key(mech, f"{prefix}:{_cache.source_fingerprint()}".encode(), cc, flags)
            so = directory / f"{prefix}_{key}.so"
            if not so.is_file():
                directory.mkdir(parents=True, exist_ok=True)
                fns = {k: _renamed(f, f"{prefix}_{k}") for k, f in build().items()}
                with tempfile.TemporaryDirectory(dir=directory) as tmp:
                    c_path, _ = generate_c(fns, Path(tmp), f"{prefix}_lib")
                    _compile(c_path, so, cc, flags)
            return {k: ca.external(f"{prefix}_{k}", str(so)) for k in names}, "compiled", so, None
        except (PrrDynError, OSError, RuntimeError, subprocess.SubprocessError) as exc:
            problem = f"building or loading the compiled library failed: {exc}"
    return dict(build()), "vm", None, problem


def load_compiled(mech, *, funcs: reduced.ReducedFunctions | None = None,
                  cache: str | Path | None = None, flags=CFLAGS) -> Compiled:
    """The compiled library of ``mech`` from the cache, built if absent (see
    the module docstring); the VM with one warning if no compiler works."""
    global _warned_vm
    funcs = funcs or reduced.reduced_functions(mech)
    functions, backend, so, problem = load_library(
        mech, c_prefix(mech), funcs.names, funcs.functions, cache=cache, flags=flags)
    if problem and not _warned_vm:
        warnings.warn(f"prr_dyn: {problem}; using CasADi's virtual machine instead "
                      "(same results, roughly 3-10x slower)", RuntimeWarning, stacklevel=2)
        _warned_vm = True
    return Compiled(functions, backend, so, funcs)


# --------------------------------------------------------------------------
# command line: prr-dyn export
# --------------------------------------------------------------------------

def _cli(args) -> int:
    from prr_dyn.model.mechanism import load
    mech = load(args.model, args.yaml)
    paths = write_export(mech, args.out, compile=args.compile, progress=True)
    print(f"{mech!r}")
    for kind, p in paths.items():
        if not kind.startswith("casadi:"):
            print(f"{kind:8s} {p}")
    n = sum(k.startswith("casadi:") for k in paths)
    print(f"casadi   {n} files in {Path(args.out)}")
    return 0


def add_subparser(sub) -> None:
    """Register ``prr-dyn export [MODEL] --out DIR [--yaml FILE] [--compile]``."""
    p = sub.add_parser("export", help="write C code, .casadi files and a README of the model")
    p.add_argument("model", nargs="?", default="prr",
                   help="built-in name (prr, five_bar, five_bar_yaml) or URDF path")
    p.add_argument("--yaml", default=None, help="Extended-URDF YAML side file")
    p.add_argument("--out", required=True, help="output directory (created)")
    p.add_argument("--compile", action="store_true",
                   help="also build lib<model>_dyn.so with the system C compiler")
    p.set_defaults(func=_cli)
