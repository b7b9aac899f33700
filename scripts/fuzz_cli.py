"""Fuzz the command-line contract: random ``prr-dyn`` commands and mutated input files.

Draws ``--cases`` distinct cases (prr_dyn.testing.cli_fuzz: ``check`` on the
vendored models over seeds and sample counts; ``run``, ``tune``, ``sweep``
and ``export`` on mutated experiment files and sweep specs, with valid and
invalid options), runs each in a child process under a time limit
(prr_dyn.testing.sandbox.run_payloads: batches of cases per child, a case
that runs out of time counted as a timeout, confirmed alone) and prints the
outcome counts: success, typed error (by class), check failed, and the
violations: traceback, contract (an exit status or stderr outside the
contract of prr_dyn/cli.py), timeout, crash. The command of every violation
and timeout is listed.

    python scripts/fuzz_cli.py --cases 1000 --seed 0 [--timeout 60] [--batch 50] [--json FILE]

The compiled libraries (model queries, closed loops) come from the compile
cache ($PRR_DYN_CACHE, shared by the children); ``--warm`` first runs the
unmutated command of each kind once, without a time limit, so that no case
pays for a first compile. Exit status 1 if any case gave a traceback, broke
the contract or crashed.
"""
from __future__ import annotations

import argparse
import collections
import json
import sys
import time

from prr_dyn.testing import cli_fuzz
from prr_dyn.testing.sandbox import run_payloads

#: Outcomes listed with their command, and those that fail the run.
LISTED = ("traceback", "contract", "hang", "crash")
FAILING = ("traceback", "contract", "crash")


def warm_cases() -> list:
    """The unmutated command of each kind on every model and experiment file they use."""
    out = [cli_fuzz.Case(("check", *m, "--samples", "1")) for m in cli_fuzz.vendored_models()]
    for data in cli_fuzz.experiment_bases().values():
        files = (("exp.yaml", cli_fuzz.yaml.safe_dump(data)),)
        for c in ("pid", "ct"):
            out.append(cli_fuzz.Case(("run", "{dir}/exp.yaml", "--controller", c, "--out", "{dir}/o",
                                      "--json"), files))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds per case (default 60)")
    parser.add_argument("--batch", type=int, default=50, help="cases per child process")
    parser.add_argument("--commands", nargs="+", default=list(cli_fuzz.COMMANDS))
    parser.add_argument("--warm", action="store_true", help="build the compile cache first")
    parser.add_argument("--json", default=None, help="write every case and outcome here")
    parser.add_argument("--budget", type=float, default=None,
                        help="seconds: start no batch after this (the rest is reported as not run)")
    args = parser.parse_args(argv)

    target = "prr_dyn.testing.cli_fuzz:run_command"
    if args.warm:
        t = time.perf_counter()
        warm = run_payloads([c.as_dict() for c in warm_cases()], 3600.0, 600.0, target)
        print(f"warm-up: {len(warm)} commands in {time.perf_counter() - t:.1f} s "
              f"({dict(collections.Counter(o.kind for o in warm))})")
    t0 = time.perf_counter()
    cases = cli_fuzz.draw(args.cases, args.seed, tuple(args.commands))
    t1 = time.perf_counter()
    outcomes = []
    for k in range(0, len(cases), args.batch):
        if args.budget is not None and time.perf_counter() - t1 > args.budget:
            print(f"  time budget {args.budget:g} s spent: {len(cases) - k} cases not run",
                  file=sys.stderr, flush=True)
            cases = cases[:k]
            break
        batch = run_payloads([c.as_dict() for c in cases[k:k + args.batch]], args.timeout, 120.0, target)
        outcomes += batch
        print(f"  {len(outcomes)}/{len(cases)} cases, {time.perf_counter() - t1:.0f} s, violations so far "
              f"{sum(o.kind in FAILING for o in outcomes)}", file=sys.stderr, flush=True)
        for c, o in zip(cases[k:k + args.batch], batch, strict=True):
            if o.kind in LISTED:
                print(f"  {o.kind}: {c.command}", file=sys.stderr, flush=True)
    t2 = time.perf_counter()

    names = {"ok": "success", "typed": "typed error", "check_failed": "check failed",
             "traceback": "TRACEBACK", "contract": "CONTRACT", "hang": "TIMEOUT", "crash": "CRASH"}
    table = collections.Counter()
    for c, o in zip(cases, outcomes, strict=True):
        key = names.get(o.kind, o.kind) + (f": {o.error}" if o.kind in ("typed", "traceback", "contract")
                                           else "")
        table[(c.argv[0], key)] += 1
    print(f"{len(cases)} cases (seed {args.seed}; "
          f"{dict(collections.Counter(c.argv[0] for c in cases))}), drawn in {t1 - t0:.1f} s, "
          f"run in {t2 - t1:.1f} s ({len(cases) / max(t2 - t1, 1e-9):.2f} cases/s, time limit "
          f"{args.timeout:g} s)")
    width = max(len(f"{a} {b}") for a, b in table)
    for (command, key), count in sorted(table.items()):
        print(f"  {command + ' ' + key:{width}s}  {count:5d}")
    totals = collections.Counter(names.get(o.kind, o.kind) for o in outcomes)
    print("totals: " + ", ".join(f"{k} {v}" for k, v in sorted(totals.items())))
    for c, o in zip(cases, outcomes, strict=True):
        if o.kind in LISTED:
            print(f"\n{names[o.kind]} ({o.seconds:.1f} s): {c.command}\n  files: {c.label or '-'}"
                  f"\n  {o.error or ''} {o.message}\n{o.detail}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump([{"case": c.as_dict(), "outcome": o.__dict__}
                       for c, o in zip(cases, outcomes, strict=True)], f, indent=1)
    return 1 if any(o.kind in FAILING for o in outcomes) else 0


if __name__ == "__main__":
    sys.exit(main())
