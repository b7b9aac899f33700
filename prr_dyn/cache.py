"""The on-disk cache of derived artefacts: compiled libraries, serialized
CasADi functions (:func:`save_functions`), URDF validation verdicts.

Location: ``$PRR_DYN_CACHE``, else ``$XDG_CACHE_HOME/prr_dyn``, else
``~/.cache/prr_dyn``. Entries are named by a key hashing everything they
derive from (the model description, the versions of the tools, and
:func:`source_fingerprint`, the sources of the code that derives them), and
written under a temporary name then renamed (atomic on POSIX), so concurrent
processes never read a half-written entry. This module imports nothing
heavy: the model layer uses it as well as the symbolic layer.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

__all__ = ["cache_dir", "source_fingerprint", "model_hash", "key", "save_functions",
           "load_functions"]

_fingerprint: str | None = None


def cache_dir() -> Path:
    """``$PRR_DYN_CACHE``, else ``$XDG_CACHE_HOME/prr_dyn``, else ``~/.cache/prr_dyn``."""
    if os.environ.get("PRR_DYN_CACHE"):
        return Path(os.environ["PRR_DYN_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "prr_dyn"


def source_fingerprint() -> str:
    """sha256 of the sources that derive the cached functions (every module
    of :mod:`prr_dyn.symbolic` and :mod:`prr_dyn.model`), so that an entry is
    rebuilt whenever that code changes, without deriving it to find out."""
    global _fingerprint
    if _fingerprint is None:
        h = hashlib.sha256()
        root = Path(__file__).resolve().parent
        for sub in ("symbolic", "model"):
            for f in sorted((root / sub).glob("*.py")):
                h.update(f.name.encode())
                h.update(f.read_bytes())
        _fingerprint = h.hexdigest()
    return _fingerprint


def model_hash(mech) -> str:
    """sha256 of what a mechanism's derived functions depend on: the URDF,
    the loop anchor frames and placements, the actuated joints, and the task
    (its frame and coordinates: the task pose and Jacobian functions)."""
    d = mech.description
    h = hashlib.sha256()
    xml = d.urdf_xml.encode() if isinstance(d.urdf_xml, str) else bytes(d.urdf_xml)
    h.update(xml)
    for lp in mech.loop_frames:
        h.update(repr((lp.name, lp.kind, lp.pred_frame, lp.succ_frame)).encode())
        for f in (lp.pred_frame, lp.succ_frame):
            h.update(mech.model.frames[f].placement.homogeneous.tobytes())
    h.update(repr(tuple(mech.actuated_joints)).encode())
    task = (getattr(mech, "task_frame", None), tuple(getattr(mech, "task_coordinates", ()) or ()))
    h.update(repr(task).encode())
    return h.hexdigest()


def key(**parts) -> str:
    """32 hex digits of sha256 over the JSON of ``parts``."""
    blob = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def save_functions(directory: Path, functions: dict, meta: dict) -> None:
    """Serialize casadi Functions (``<name>.casadi``) and a JSON-able ``meta``
    into ``directory``, through a temporary directory renamed into place;
    a cache that cannot be written is skipped."""
    try:
        directory.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{directory.name}.", dir=directory.parent))
        for name, f in functions.items():
            f.save(str(tmp / f"{name}.casadi"))
        (tmp / "meta.json").write_text(json.dumps(meta))
        try:
            os.rename(tmp, directory)
        except OSError:                      # another process was first
            shutil.rmtree(tmp, ignore_errors=True)
    except OSError:
        pass


def load_functions(directory: Path, names) -> tuple[dict, dict]:
    """({name: casadi.Function}, meta) saved by :func:`save_functions`;
    OSError if absent."""
    import casadi as ca
    meta = json.loads((directory / "meta.json").read_text())
    return {name: ca.Function.load(str(directory / f"{name}.casadi")) for name in names}, meta
