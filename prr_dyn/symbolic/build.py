"""Building generated C into a cached shared library, and loading it.

:func:`load_library` is the one compile path of prr-dyn (the model queries
of :func:`prr_dyn.symbolic.export.load_compiled` and the simulator's step of
:func:`prr_dyn.symbolic.step.load_step`): it writes one C file per function
(:mod:`prr_dyn.symbolic.codegen`), compiles them to objects in parallel
(:data:`JOBS` compiler processes) with per-function optimization flags
(:func:`optimization_flags`), links one shared library and loads it with
``casadi.external``.

Cache (:mod:`prr_dyn.cache`: ``$PRR_DYN_CACHE``, else
``$XDG_CACHE_HOME/prr_dyn``, else ``~/.cache/prr_dyn``); the library's name
holds a key hashing the model description, the CasADi version, the
compiler (path and ``--version``), a flags override and the sources of the
code that derives the functions (:func:`cache_key`), so that a warm cache
is loaded without deriving anything. It is
linked to a temporary name and renamed (atomic on POSIX), so concurrent
processes never load a half-written file. Without a working compiler the
functions run on CasADi's virtual machine, with one :class:`RuntimeWarning`.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import warnings
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

import casadi as ca

from prr_dyn import cache as _cache
from prr_dyn import progress
from prr_dyn.errors import PrrDynError

from .codegen import generate_sources, prefixed_functions
from .fast import Compiled

__all__ = ["find_compiler", "cache_key", "optimization_flags", "compile_library",
           "load_library", "BASE_FLAGS", "HOT", "SMALL_SOURCE", "LARGE_SOURCE", "JOBS", "PROGRESS_DELAY"]

#: Flags of every object. No -ffast-math (it reorders float operations and
#: assumes no NaN, which breaks the NaN checks and agreement with the VM to
#: round-off) and no -march=native (a cached library must run on any
#: machine of the architecture).
BASE_FLAGS = ("-fPIC",)

#: The simulator's and controllers' per-sample calls (the plant step, its
#: forward dynamics, the task kinematics, the fused model query, closure,
#: hcg, phi, K; the compiled loop's law and chunks of
#: :mod:`prr_dyn.simulation.loop`): -O1 below :data:`LARGE_SOURCE`. Every other function, and any source
#: above LARGE_SOURCE, compiles with -O0 unless it is below
#: :data:`SMALL_SOURCE` (then -O1: every planar built-in).
#: Measured on the 6-UPS (gcc 12, one file per function; compile times are
#: wall times on the shared 2-core machine, call times in µs): -O2 and -Os run
#: no faster than -O1 (hcg 9.9 / 9.5 / 9.7 µs per call) and compile 2-10×
#: longer (Y_slotine_li 145 s -O2, 46 s -Os, 10.5 s -O1, 1.3 s -O0); -O0
#: runs 2-4× slower than -O1 (hcg 29 µs, Y_slotine_li 41 µs vs 10 µs):
#: tens of µs per control sample, against tens of seconds of compilation
#: per function at -O1 (~7 s per MB of C).
HOT = frozenset({"closure", "hcg", "phi", "K", "step", "plant_fd", "task", "model",
                 "law", "chunk1", "chunk10", "chunk100"})

#: Sources below this size (bytes) compile in well under a second at -O1.
SMALL_SOURCE = 200_000

#: Above this size (bytes) a source compiles with -O0 even if hot.
LARGE_SOURCE = 1_000_000

#: Seconds (wall) a build runs before its progress shows (stderr,
#: :func:`prr_dyn.progress.building`: what is built, files done out of the
#: total, elapsed): a warm cache or a small library stays silent.
PROGRESS_DELAY = 2.0

#: Compiler processes at once (the development machine has 2 cores).
JOBS = max(1, min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 2))

_warned_vm = False


def optimization_flags(name: str, source: Path) -> tuple[str, ...]:
    """Compiler flags of function ``name``'s object, whose C file is
    ``source`` (see :data:`HOT`)."""
    size = Path(source).stat().st_size
    fast = size < SMALL_SOURCE or (name in HOT and size < LARGE_SOURCE)
    return (*BASE_FLAGS, "-O1" if fast else "-O0")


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


def cache_key(mech, identity: str, compiler: tuple[str, str], flags=None) -> str:
    """Key of a compiled library: the model description
    (:func:`prr_dyn.cache.model_hash`), the CasADi version, the compiler,
    an explicit ``flags`` override (None: the policy of
    :func:`optimization_flags`) and ``identity`` (the library's prefix and
    :func:`prr_dyn.cache.source_fingerprint`, which covers the code that
    derives the functions and this module's flag policy): a warm cache is
    found without deriving or generating anything."""
    return _cache.key(model=_cache.model_hash(mech), casadi=ca.__version__, compiler=list(compiler),
                      flags=None if flags is None else list(flags), identity=identity)


def _run(cmd, what):
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    if r.returncode != 0:
        raise PrrDynError(f"{cmd[0]} failed on {what}: {r.stderr.strip()[:2000]}")


def compile_library(sources: dict, so_path: Path, compiler: tuple[str, str], flags: dict,
                    jobs: int = JOBS, on_file=None, link=()) -> Path:
    """Compile ``sources`` ({name: C path}) to objects, ``jobs`` at a time,
    largest first, with ``flags[name]``; link them into ``so_path``
    (through a temporary file and an atomic rename), with the shared
    libraries ``link`` (absolute paths) whose functions they call.
    ``on_file(name)`` is called as each object is done (progress)."""
    so_path = Path(so_path)
    with tempfile.TemporaryDirectory(prefix=".objects.", dir=so_path.parent) as tmp:
        order = sorted(sources, key=lambda k: -Path(sources[k]).stat().st_size)
        objects = {k: Path(tmp) / f"{Path(sources[k]).stem}.o" for k in order}
        with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
            futures = {pool.submit(_run, [compiler[0], *flags[k], "-c", str(sources[k]), "-o",
                                          str(objects[k])], sources[k]): k for k in order}
            for fut in as_completed(futures):
                fut.result()
                if on_file is not None:
                    on_file(futures[fut])
        fd, out = tempfile.mkstemp(prefix=f".{so_path.name}.", suffix=".tmp", dir=so_path.parent)
        os.close(fd)
        try:
            _run([compiler[0], "-shared", *BASE_FLAGS, *map(str, objects.values()), *map(str, link),
                  "-o", out, "-lm"], so_path.name)
            os.replace(out, so_path)
        finally:
            if os.path.exists(out):
                os.unlink(out)
    return so_path


def load_library(mech, functions, prefix: str, basename: str, *, names=None, symbolic=None,
                 cache: str | Path | None = None, flags=None, what: str = "model functions",
                 one_file: bool = False, link=()) -> Compiled:
    """``functions`` compiled into the cache and loaded (C names
    ``<prefix>_<name>``), or on CasADi's VM (one :class:`RuntimeWarning` per
    process) if no compiler works.

    ``functions`` is {name: casadi.Function}, or a callable returning it
    that is called only on a cache miss or for the VM: with a warm cache the
    library is loaded by ``casadi.external`` without deriving anything
    (``names`` then lists the functions). ``flags`` (a tuple) overrides
    :func:`optimization_flags` for every file. ``one_file``: every function
    in one C file (:func:`~prr_dyn.symbolic.codegen.generate_sources`; the
    flags of its first function), for functions that share most of their
    code. ``link``: compiled libraries (absolute paths) whose functions
    ``functions`` call as ``casadi.external`` s (the compiled loop calls the
    plant step's library): the generated C declares them, the link resolves
    them, and the library's key must name them (the caller's ``basename``).
    """
    global _warned_vm
    build = functions if callable(functions) else (lambda: functions)
    names = tuple(names if names is not None else functions)
    cc = find_compiler()
    problem = None if cc else "no C compiler found (set $CC)"
    if cc:
        directory = Path(cache) if cache is not None else _cache.cache_dir()
        try:
            key = cache_key(mech, f"{prefix}:{basename}:{_cache.source_fingerprint()}", cc, flags)
            so = directory / f"{basename}_{key}.so"
            per_file = None
            if not so.is_file():
                directory.mkdir(parents=True, exist_ok=True)
                files = 1 if one_file else len(names)
                with tempfile.TemporaryDirectory(dir=directory) as tmp, \
                        progress.building(f"{what} of {mech.name}", files, delay=PROGRESS_DELAY) as shown:
                    shown.stage("deriving the functions")
                    fns = build()
                    shown.stage("writing C")
                    sources, _ = generate_sources(prefixed_functions(fns, prefix), Path(tmp), basename,
                                                  one_file=one_file)
                    per_file = {k: tuple(flags) if flags else optimization_flags(k, p)
                                for k, p in sources.items()}
                    shown.stage("compiling")
                    compile_library(sources, so, cc, per_file, on_file=shown.file_done, link=link)
            loaded = {k: ca.external(f"{prefix}_{k}", str(so)) for k in names}
            return Compiled(loaded, "compiled", so, symbolic, per_file)
        except (PrrDynError, OSError, RuntimeError, subprocess.SubprocessError) as exc:
            problem = f"building or loading the compiled library failed: {exc}"
    functions = dict(build())        # a model the symbolic layer refuses raises here, unwarned
    if not _warned_vm:
        warnings.warn(f"prr_dyn: {problem}; {what} on CasADi's virtual machine instead "
                      "(same results, roughly 3-10x slower)", RuntimeWarning, stacklevel=3)
        _warned_vm = True
    return Compiled(functions, "vm", None, symbolic)
