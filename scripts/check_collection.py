"""Load, assemble and check every model of the example-parallel-robots
collection (tests/data/example_parallel_robots) and print the table:

    model, joints (movable joints of the URDF), loops, motors, mobility
    (nv − rank K at the assembled configuration, before locking), idle
    motions locked, assembly residual (m, rad), check verdict, seconds
    (load + property check), and where the model loads through a prr-dyn
    completion of its YAML, what the published YAML gives (the typed
    error's class; the reasons are printed below the table).

Usage: python scripts/check_collection.py [--samples 20] [--seed 0] [--markdown]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import yaml

import prr_dyn
from prr_dyn.errors import PrrDynError
from prr_dyn.model import properties

ROOT = Path(__file__).resolve().parent.parent / "tests" / "data" / "example_parallel_robots"


def movable_joints(urdf: Path) -> int:
    from prr_dyn.model.description import parse_xml_safely
    robot = parse_xml_safely(urdf.read_bytes(), str(urdf))
    return sum(j.get("type") != "fixed" for j in robot.findall("joint"))


def row(name: str, entry: dict, samples: int, seed: int) -> list[str]:
    urdf, side = ROOT / entry["urdf"], ROOT / entry["yaml"]
    loops = len(yaml.safe_load(side.read_text())["closed_loop"])
    start = time.perf_counter()
    try:
        mech = prr_dyn.load(urdf, side)
        report = mech.load_report
        check = properties.run(mech, samples=samples, seed=seed)
        verdict = "PASSED" if check.passed else "FAILED " + ",".join(
            k for k, ok in check.verdicts().items() if not ok)
        cells = [str(mech.n), str(report.mobility), str(len(report.idle_motions)),
                 f"{report.assembly_residual:.1e}", verdict]
    except PrrDynError as exc:
        cells = ["-", "-", "-", "-", f"{type(exc).__name__}"]
    return [name, str(movable_joints(urdf)), str(loops)] + cells + [f"{time.perf_counter() - start:.1f}"]


def published(entry: dict) -> tuple[str, str | None]:
    """What the published YAML gives when a completion is loaded instead:
    (cell, reason or None)."""
    if entry["verbatim_yaml"] == entry["yaml"]:
        return "=", None
    try:
        prr_dyn.load(ROOT / entry["urdf"], ROOT / entry["verbatim_yaml"])
    except PrrDynError as exc:
        return type(exc).__name__, str(exc)
    return "loads", None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    index = yaml.safe_load((ROOT / "index.yaml").read_text())
    head = ["model", "joints", "loops", "motors", "mobility", "idle", "residual", "check", "s",
            "published yaml"]
    rows, reasons = [], []
    for name, entry in index.items():
        cell, reason = published(entry)
        rows.append(row(name, entry, args.samples, args.seed) + [cell])
        if reason:
            reasons.append(f"{name} (published robot.yaml): {reason}")
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    fmt = ("| " + " | ".join(f"{{:{w}}}" for w in widths) + " |") if args.markdown else \
        "  ".join(f"{{:{w}}}" for w in widths)
    print(fmt.format(*head))
    if args.markdown:
        print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print(fmt.format(*r))
    print(f"{sum(r[7] == 'PASSED' for r in rows)} of {len(rows)} pass with {args.samples} samples")
    for reason in reasons:
        print(reason)
    return 0 if all(r[7] == "PASSED" for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
