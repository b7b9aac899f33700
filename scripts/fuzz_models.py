"""Fuzz the model loader: many malformed variants of the built-in files.

Draws ``--cases`` distinct mutated models (prr_dyn.testing.mutations, a
fixed hypothesis seed), runs each in a child process under a time limit
(prr_dyn.testing.sandbox: load, state and forward dynamics at neutral, the
property suite on two samples) and prints a table of outcomes: success,
typed error by class, failures (untyped exception, NaN/inf in an output,
hang, crash). Every failure is listed with its mutations.

    python scripts/fuzz_models.py --cases 500 --seed 0 [--batch 100] [--json FILE]

Exit status 1 if any case failed.
"""
from __future__ import annotations

import argparse
import collections
import json
import sys
import time

from prr_dyn.testing.mutations import draw_cases
from prr_dyn.testing.sandbox import run_cases


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch", type=int, default=100, help="cases per child process")
    parser.add_argument("--max-mutations", type=int, default=3)
    parser.add_argument("--timeout", type=float, default=10.0, help="seconds per case")
    parser.add_argument("--json", default=None, help="write every case and outcome here")
    parser.add_argument("--messages", action="store_true", help="list each distinct typed message")
    args = parser.parse_args(argv)

    t0 = time.perf_counter()
    cases = draw_cases(args.cases, args.seed, args.max_mutations)
    rendered = [c.render() for c in cases]
    t1 = time.perf_counter()
    outcomes = []
    for k in range(0, len(cases), args.batch):
        outcomes += run_cases([(u, y) for u, y, _ in rendered[k:k + args.batch]], args.timeout)
    t2 = time.perf_counter()

    table = collections.Counter()
    for o in outcomes:
        if o.kind == "ok":
            table["success (all outputs finite)" + ("" if o.checks_passed else ", a property check failed")] += 1
        elif o.kind == "typed":
            table[f"typed error: {o.error}"] += 1
        else:
            table[f"FAILURE: {o.kind}" + (f" {o.error}" if o.error else "")] += 1
    print(f"{len(cases)} cases (seed {args.seed}, 1-{args.max_mutations} mutations each, "
          f"bases {dict(collections.Counter(c.base for c in cases))})")
    print(f"drawn and rendered in {t1 - t0:.1f} s, run in {t2 - t1:.1f} s "
          f"({len(range(0, len(cases), args.batch))} batch(es) of <= {args.batch})")
    width = max(len(k) for k in table)
    for key in sorted(table, key=lambda k: (k.startswith("FAILURE"), k)):
        print(f"  {key:{width}s}  {table[key]:5d}")
    warned = sum(1 for o in outcomes if o.warnings)
    print(f"  ({warned} case(s) emitted Python warnings; slowest case {max(o.seconds for o in outcomes):.2f} s)")
    failures = [(c, r, o) for c, r, o in zip(cases, rendered, outcomes, strict=True) if o.failed]
    for case, (_, _, labels), o in failures:
        print(f"\nFAILURE {o.kind} {o.error or ''}: {case.base}: {'; '.join(labels)}\n  {o.message}\n  {o.detail}")
    if args.messages:
        seen = collections.Counter((o.error, o.message.split(": ", 1)[-1][:160]) for o in outcomes
                                   if o.kind == "typed")
        for (error, message), count in sorted(seen.items()):
            print(f"{count:4d} {error}: {message}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump([{"case": c.as_dict(), "labels": r[2], "outcome": o.__dict__}
                       for c, r, o in zip(cases, rendered, outcomes, strict=True)], f, indent=1)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
