"""The controller export's done criterion on the Gough-Stewart platform.

    python scripts/check_controller_export.py [--out DIR] [--json]

Runs ``prr-dyn export stewart --controller as --experiment stewart-6dof
--check`` twice, with the experiment named and with the path of its file
(``prr_dyn/experiment_files/stewart-6dof.yaml``), each the whole run (2646
samples at 1 kHz): the A-S law's C replays the run that ``prr-dyn run
stewart-6dof --controller as`` makes (the compiled law in the loop, the
file's bandwidth 213.1 rad/s) and the harness compares every sample's force.
Prints per command the exit status, the wall time (s) and the harness's
report (largest per-sample relative force difference and of the initial
state); exit status 0 iff both commands exit 0.

Too long for the test suite: 35-75 s per command on two cores shared with
other work and a warm compile cache, most of it the C compiler on the
2.3 MB law source (4 min for both in the test suite's cold private cache);
``PRR_DYN_STEWART_EXPORT=1 pytest tests/test_controller_export.py -k stewart``
runs this script as a test.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENT_FILE = ROOT / "prr_dyn" / "experiment_files" / "stewart-6dof.yaml"


def check(experiment: str, out: Path) -> dict:
    """Run the export with ``--check`` into ``out``: exit status, wall time (s), harness report."""
    cmd = [sys.executable, "-m", "prr_dyn.cli", "export", "stewart", "--controller", "as",
           "--experiment", experiment, "--check", "--out", str(out)]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t0
    report = {k: float(v) for k, v in re.findall(r"^(\w+) ([-+0-9.e]+)$", r.stdout, re.M)}
    return {"experiment": experiment, "status": r.returncode, "wall_s": round(wall, 1), **report,
            **({"stderr": r.stderr.strip()[-2000:]} if r.returncode else {})}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=None, help="directory of the two exports (default a temporary one)")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.out or tmp)
        results = [check("stewart-6dof", base / "by-name"), check(str(EXPERIMENT_FILE), base / "by-path")]
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for r in results:
            print(f"{r['experiment']}: exit {r['status']}, {r['wall_s']} s, samples {r.get('samples')}, "
                  f"max_relative_error {r.get('max_relative_error')}, "
                  f"init_max_relative_error {r.get('init_max_relative_error')}")
            if r["status"]:
                print(r.get("stderr", ""))
    return 0 if all(r["status"] == 0 for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
