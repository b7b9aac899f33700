"""Compare two ``prr-dyn reproduce`` outputs, number by number.

Every JSON file under the first directory (``claims.json``, ``json/*.json``)
is flattened to {path: value} and compared with its namesake under the
second: numbers by relative difference (wall times and real-time factors
skipped), everything else for equality. Prints the differing entries (up to ``--show``), the
count and the largest relative difference of a number present in both;
exits 1 if that exceeds ``--rtol`` (default 0: bit-identical numbers).

    python scripts/compare_reproduce.py OLD/runs/reproduce NEW/runs/reproduce [--rtol 1e-12]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def flat(x, path=""):
    """(path, leaf) pairs of a JSON document."""
    if isinstance(x, dict):
        for k, v in x.items():
            yield from flat(v, f"{path}/{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from flat(v, f"{path}[{i}]")
    else:
        yield path, x


def is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def compare(old: Path, new: Path, show: int = 40) -> tuple[int, float, str]:
    """(number of differing entries, largest relative difference of a number in both, where)."""
    count, worst, where = 0, 0.0, ""
    for fa in sorted(old.rglob("*.json")):
        fb = new / fa.relative_to(old)
        if not fb.exists():
            print(f"missing in the second: {fb}")
            count += 1
            continue
        da, db = dict(flat(json.loads(fa.read_text()))), dict(flat(json.loads(fb.read_text())))
        for k in sorted(set(da) | set(db)):
            va, vb = da.get(k, "<none>"), db.get(k, "<none>")
            if va == vb or any(w in k for w in ("wall", "seconds", "elapsed", "real_time")):
                continue
            if is_number(va) and is_number(vb):
                r = abs(va - vb) / max(abs(va), abs(vb), 1e-300)
                if r > worst:
                    worst, where = r, f"{fa.name}{k}: {va} vs {vb}"
            count += 1
            if count <= show:
                print(f"{fa.name} {k}: {va!r} | {vb!r}")
    return count, worst, where


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    p.add_argument("--rtol", type=float, default=0.0, help="largest accepted relative difference of a number")
    p.add_argument("--show", type=int, default=40, help="differing entries printed at most")
    a = p.parse_args(argv)
    count, worst, where = compare(a.old, a.new, a.show)
    print(f"{count} differing entries (new or changed fields included); largest relative difference "
          f"of a number in both: {worst:.3g}" + (f" ({where})" if where else ""))
    return 1 if worst > a.rtol else 0


if __name__ == "__main__":
    sys.exit(main())
