"""Load and check model files in a child process under a time limit
(:func:`run_cases`), or run any other JSON-described case there
(:func:`run_payloads`, e.g. a ``prr-dyn`` command line of
:mod:`prr_dyn.testing.cli_fuzz`).

A hang inside compiled code (Pinocchio, urdfdom, LAPACK) cannot be
interrupted from Python, so every case runs in a child process. To keep the
cost of a process start (about 1.5 s: pinocchio, yourdfpy, trimesh) low,
one child runs a batch of cases in order and reports on its stdout, one
line each, ``start i`` before case i and ``result {json}`` after it. The
parent (:func:`run_cases`) watches the lines:

* a case whose result does not arrive within the time limit (plus
  :data:`WATCHDOG_MARGIN`) of its ``start`` is a hang of *that* case: the
  child's process group is killed and a new child resumes the batch at the
  next case;
* a child that dies (a crash in compiled code) mid-case is attributed to
  the case it had started; the batch resumes at the next case;
* either verdict is confirmed by rerunning the case alone, with twice the
  time limit (a slow machine, or state left by an earlier case, is not
  blamed on this case).

Inside the child each case also runs under ``signal.setitimer`` with the
same limit, which stops hangs in Python code without losing the child.

What a case exercises (:func:`exercise`): the path of
``prr-dyn check --samples 2 --json``: ``load``, the state at the neutral
configuration with forward dynamics, then the property suite on two
samples, the report serialized as strict JSON. The outcome is ``ok`` (every
output finite), ``typed`` (a :class:`~prr_dyn.errors.PrrDynError`), or a
failure: ``untyped`` (any other exception, with its traceback),
``nonfinite`` (a NaN or inf in an output), ``hang`` or ``crash``; and a
typed error whose message names no element (:func:`names_an_element`) is
the failure ``unnamed``.
"""
from __future__ import annotations

import json
import os
import queue
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Outcomes that are not failures.
ACCEPTABLE = ("ok", "typed")

#: The parent's watchdog waits this fraction of the time limit longer than
#: the child's own timer, so that a hang in Python code is reported by the
#: child (which keeps running) rather than by killing it.
WATCHDOG_MARGIN = 0.5


@dataclass
class Outcome:
    """How one case ended (see the module docstring for ``kind``)."""
    kind: str
    error: str | None = None       # exception class name
    message: str = ""
    detail: str = ""               # traceback, non-finite outputs, stderr tail
    checks_passed: bool | None = None
    warnings: list = field(default_factory=list)
    seconds: float = 0.0

    @property
    def failed(self) -> bool:
        return self.kind not in ACCEPTABLE


class CaseTimeout(BaseException):
    """Raised by the in-child timer (a BaseException, so no ``except
    Exception`` in the code under test swallows it)."""


def _nonfinite(tree, path="") -> list:
    if isinstance(tree, dict):
        return [p for k, v in tree.items() for p in _nonfinite(v, f"{path}.{k}" if path else str(k))]
    if isinstance(tree, (list, tuple, np.ndarray)):
        return [p for i, v in enumerate(tree) for p in _nonfinite(v, f"{path}[{i}]")]
    if isinstance(tree, (float, np.floating)) and not np.isfinite(tree):
        return [f"{path}={tree}"]
    return []


def exercise(urdf_path: str, yaml_path: str | None, backend: str = "pinocchio") -> Outcome:
    """Load the files and run the ``prr-dyn check --samples 2 --json`` path,
    on the Pinocchio back end by default: the compiled one would compile a
    query library for every mutated file (seconds each), and it raises the
    same typed errors as the Pinocchio path by construction (it falls back
    to that path's own checks; tests/test_backends.py)."""
    from prr_dyn.errors import PrrDynError
    from prr_dyn.model import properties
    from prr_dyn.model.mechanism import load
    from prr_dyn.model.state import forward_dynamics

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            mech = load(urdf_path, yaml_path)
            mech.backend = backend
            s = mech.state(mech.neutral[mech.idx_qa], np.full(mech.n, 0.1))
            outputs = {"neutral": {"H": s.H, "C": s.C, "G": s.G, "q": s.q,
                                   "qdd_a": forward_dynamics(s, np.zeros(mech.n))}}
            report = properties.run(mech, samples=2, seed=0)
            outputs["report"] = report.as_dict()
            bad = _nonfinite(outputs)
            if bad:
                return Outcome("nonfinite", detail=", ".join(bad[:8]),
                               warnings=[str(w.message) for w in caught])
            json.dumps(outputs["report"], allow_nan=False)
            return Outcome("ok", checks_passed=report.passed, warnings=[str(w.message) for w in caught])
        except PrrDynError as exc:
            return Outcome("typed", type(exc).__name__, str(exc), warnings=[str(w.message) for w in caught])
        except Exception as exc:  # the failure the fuzzer looks for
            return Outcome("untyped", type(exc).__name__, str(exc), traceback.format_exc(limit=-6),
                           warnings=[str(w.message) for w in caught])


def _identifiers(urdf: str, yaml_text: str | None) -> set:
    """Names a message may cite: URDF name/link/frame attribute values, YAML
    keys and string leaves."""
    import yaml

    found = set(re.findall(r'\b(?:name|link|frame)="([^"]+)"', urdf))
    todo = [yaml.safe_load(yaml_text)] if yaml_text else []
    while todo:
        node = todo.pop()
        if isinstance(node, dict):
            found.update(str(k) for k in node)
            todo += list(node.values())
        elif isinstance(node, list):
            todo += node
        elif isinstance(node, str):
            found.add(node)
    return found


def names_an_element(message: str, urdf: str, yaml_text: str | None) -> bool:
    """Whether an error message names what it is about: an element tag
    (``<limit>``, ``<joint> number 2``), a YAML entry (``closed_loop[0]``)
    or, quoted, a name of the files (``joint 'elbow_1'``, ``'name_mot'``)."""
    if re.search(r"<[A-Za-z_]+[ >]", message):
        return True
    names = _identifiers(urdf, yaml_text)
    if any(f"{key}[" in message for key in names):           # a YAML entry: closed_loop[0]
        return True
    quoted = re.findall(r"'([^']*)'", message)
    # a loop of the YAML side file is named after its two frames, 'a__b'
    return any(q in names or all(part in names for part in q.split("__")) for q in quoted)


def misbehave(urdf_path: str, yaml_path: str | None) -> Outcome:
    """A stand-in for :func:`exercise` that tests the harness itself: the
    URDF text ``hang in compiled code`` blocks the in-child timer and sleeps
    (only the parent's watchdog can end it), ``hang in python`` loops,
    ``crash`` aborts the process; anything else is ``ok``."""
    text = Path(urdf_path).read_text()
    if text == "hang in compiled code":
        signal.pthread_sigmask(signal.SIG_BLOCK, [signal.SIGALRM])
        time.sleep(3600)
    if text == "hang in python":
        while True:
            pass
    if text == "crash":
        os.abort()
    return Outcome("ok", checks_passed=True)


# -- child ----------------------------------------------------------------------
def _child(cases_file: str, start: int, case_timeout: float, target: str, mode: str = "files") -> None:
    import importlib

    module, function = target.split(":")
    # this file runs as __main__: its own functions are taken from here, not re-imported
    run = globals()[function] if module == "prr_dyn.testing.sandbox" else getattr(
        importlib.import_module(module), function)
    cases = json.loads(Path(cases_file).read_text())

    def alarm(signum, frame):
        raise CaseTimeout()
    signal.signal(signal.SIGALRM, alarm)
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(start, len(cases)):
            print(f"start {i}", flush=True)
            if mode == "files":
                urdf = Path(tmp) / f"case_{i}.urdf"
                urdf.write_text(cases[i]["urdf"])
                yaml_path = None
                if cases[i]["yaml"] is not None:
                    yaml_path = Path(tmp) / f"case_{i}.yaml"
                    yaml_path.write_text(cases[i]["yaml"])
                args = (str(urdf), None if yaml_path is None else str(yaml_path))
            else:                                       # "payload": the case itself
                args = (cases[i],)
            t0 = time.perf_counter()
            signal.setitimer(signal.ITIMER_REAL, case_timeout)
            try:
                outcome = run(*args)
            except CaseTimeout:
                outcome = Outcome("hang", detail=f"in-process timer: no result within {case_timeout} s")
            finally:
                signal.setitimer(signal.ITIMER_REAL, 0)
            outcome.seconds = time.perf_counter() - t0
            print("result " + json.dumps({"i": i, **outcome.__dict__}), flush=True)


# -- parent ---------------------------------------------------------------------
def _reader(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)


def _run_batch(cases_file: str, start: int, n: int, case_timeout: float, startup_timeout: float,
               results: dict, target: str, mode: str = "files") -> tuple[int | None, Outcome | None]:
    """Run cases start.. in one child, filling ``results``; return (index,
    outcome) of a case that hung or crashed the child, or (None, None)."""
    # the child's own timer fires first; the watchdog, WATCHDOG_MARGIN later,
    # only catches hangs in compiled code
    watchdog = case_timeout * (1 + WATCHDOG_MARGIN)
    with tempfile.TemporaryFile("w+") as err:
        # run as a script: the child imports prr_dyn only if the target does
        proc = subprocess.Popen([sys.executable, __file__, cases_file, str(start), str(case_timeout),
                                 target, mode],
                                stdout=subprocess.PIPE, stderr=err, text=True, start_new_session=True)
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=_reader, args=(proc.stdout, lines), daemon=True).start()
        current, deadline = None, time.monotonic() + startup_timeout
        try:
            while True:
                try:
                    line = lines.get(timeout=max(deadline - time.monotonic(), 0.0))
                except queue.Empty:
                    os.killpg(proc.pid, signal.SIGKILL)
                    missing = [i for i in range(start, n) if i not in results]
                    if current is None and not missing:
                        return None, None              # slow to exit after the last case
                    return (missing[0] if current is None else current), Outcome(
                        "hang", detail=f"no result within {watchdog:.3g} s "
                        "(child killed: a hang in compiled code)")
                if line is None:
                    proc.wait()
                    if current is None:
                        missing = [i for i in range(start, n) if i not in results]
                        if not missing:
                            return None, None
                        current = missing[0]
                    err.seek(0)
                    tail = err.read()[-600:]
                    return current, Outcome("crash", detail=f"child exited with status "
                                            f"{proc.returncode} during the case; stderr: {tail}")
                if line.startswith("start "):
                    current = int(line.split()[1])
                    deadline = time.monotonic() + watchdog
                elif line.startswith("result "):
                    d = json.loads(line[len("result "):])
                    index = d.pop("i")
                    results[index] = Outcome(**d)
                    current = None
                    deadline = time.monotonic() + watchdog
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def run_cases(files: list, case_timeout: float = 10.0, startup_timeout: float = 60.0,
              target: str = "prr_dyn.testing.sandbox:exercise") -> list:
    """Outcomes of ``files``, a list of (URDF text, YAML text or None), in
    order (see the module docstring for batching, attribution and the
    single rerun that confirms a hang or crash). ``case_timeout`` (s) per
    case, ``startup_timeout`` (s) for a child to start its first case;
    ``target`` ("module:function") is what each case runs, :func:`exercise`
    by default."""
    outcomes = _run_all([{"urdf": u, "yaml": y} for u, y in files], case_timeout, startup_timeout,
                        target, "files")
    for (urdf, yaml_text), outcome in zip(files, outcomes, strict=True):
        if outcome.kind == "typed" and not names_an_element(outcome.message, urdf, yaml_text):
            outcome.kind = "unnamed"
    return outcomes


def run_payloads(payloads: list, case_timeout: float, startup_timeout: float, target: str) -> list:
    """Outcomes of ``payloads`` (JSON-serializable cases), in order, as
    :func:`run_cases` runs files (batches, attribution, the confirming
    rerun): the child calls ``target(payload)`` ("module:function",
    returning an :class:`Outcome`) for each, under ``case_timeout`` (s)."""
    return _run_all(list(payloads), case_timeout, startup_timeout, target, "payload")


def _run_all(cases: list, case_timeout: float, startup_timeout: float, target: str, mode: str) -> list:
    with tempfile.TemporaryDirectory() as tmp:
        cases_file = str(Path(tmp) / "cases.json")
        Path(cases_file).write_text(json.dumps(cases))
        results: dict = {}
        start = 0
        while start < len(cases):
            index, outcome = _run_batch(cases_file, start, len(cases), case_timeout, startup_timeout,
                                        results, target, mode)
            if index is None:
                break
            results[index] = outcome
            start = index + 1
        for index, outcome in list(results.items()):      # in-child timeouts, kills, crashes
            if outcome.kind in ("hang", "crash"):
                single = _run_single(cases[index], 2 * case_timeout, startup_timeout, tmp, target, mode)
                if single.kind in ("hang", "crash"):
                    single.detail += f" (confirmed alone; in the batch: {outcome.detail})"
                results[index] = single
        return [results[i] for i in range(len(cases))]


def _run_single(case: dict, case_timeout: float, startup_timeout: float, tmp: str, target: str,
                mode: str) -> Outcome:
    one = str(Path(tmp) / "single.json")
    Path(one).write_text(json.dumps([case]))
    results: dict = {}
    index, outcome = _run_batch(one, 0, 1, case_timeout, startup_timeout, results, target, mode)
    return outcome if index is not None else results[0]


if __name__ == "__main__":
    _child(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4], sys.argv[5])
