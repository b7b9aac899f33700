"""Run ``prr-dyn check`` on every built-in mechanism and every model of the
example-parallel-robots collection (tests/data/example_parallel_robots) over
seeds and sample counts, in-process through :func:`prr_dyn.cli.main`, and
print one row per run:

    model, seed, samples, exit status, verdict (PASSED, FAILED, ERROR,
    CRASH), failing properties, error class, seconds

and a summary per model, the typed errors' messages and any warning on
stderr (e.g. a compiled library that could not be built). A collection model runs with its YAML side file
(the index's ``yaml``: the published file, or prr-dyn's completion of it)
and, where that is a completion, also with the published file verbatim
(``name [published]``).

The built-ins and the collection models with their side files are valid
models: each of their runs must pass. A published file that prr-dyn
completes may be refused with a typed error (exit 2; the summary prints
the reason), never with a crash.

Exit status 1 if any run crashed (exit status 3, or a Python traceback on
stderr or out of ``main``) or a valid model's check FAILED; else 0. A typed
error on a valid model (exit 2) is listed under the table for examination.

    python scripts/check_sweep.py                          # seeds 0-9 x samples 5 and 20
    python scripts/check_sweep.py --samples 5 --seeds 0-4 --models robot_delta wl16_like
    python scripts/check_sweep.py --list                   # the models and their arguments
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import re
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from prr_dyn import cli
from prr_dyn.model.mechanism import BUILTIN

ROOT = Path(__file__).resolve().parent.parent / "tests" / "data" / "example_parallel_robots"
ERROR_LINE = re.compile(r"prr-dyn: (?:internal )?error: (\w+): (.*)")


@dataclass(frozen=True)
class Model:
    name: str
    args: tuple[str, ...]
    valid: bool          # must pass; False: a published file that prr-dyn completes


@dataclass
class Run:
    model: Model
    seed: int
    samples: int
    status: int
    verdict: str
    failing: list
    error: str
    message: str
    seconds: float
    warnings: list


def models() -> list[Model]:
    out = [Model(name, (name,), True) for name in BUILTIN]
    index = yaml.safe_load((ROOT / "index.yaml").read_text())
    for name, entry in index.items():
        urdf = str(ROOT / entry["urdf"])
        out.append(Model(name, (urdf, "--yaml", str(ROOT / entry["yaml"])), True))
        if entry["verbatim_yaml"] != entry["yaml"]:
            out.append(Model(f"{name} [published]", (urdf, "--yaml", str(ROOT / entry["verbatim_yaml"])),
                             False))
    return out


def run_one(model: Model, seed: int, samples: int) -> Run:
    argv = ["check", *model.args, "--samples", str(samples), "--seed", str(seed), "--json"]
    out, err = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    escaped = None
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = cli.main(argv)
        except SystemExit as exc:                    # argparse: exit 2 with its usage line
            status = exc.code if isinstance(exc.code, int) else 2
        except Exception as exc:                     # main's last-resort handler let it through: a bug
            status, escaped = 3, exc
    seconds = time.perf_counter() - start
    stderr = err.getvalue()
    failing: list = []
    error = message = ""
    if escaped is not None or "Traceback (most recent call last)" in stderr:
        verdict = "CRASH"
        error = type(escaped).__name__ if escaped is not None else "traceback"
        message = str(escaped) if escaped is not None else stderr.strip().splitlines()[-1]
    elif status in (0, 1):
        report = json.loads(out.getvalue())
        verdict = "PASSED" if report["passed"] else "FAILED"
        failing = [k for k, ok in report["checks"].items() if not ok]
        if verdict == "PASSED" and status != 0 or verdict == "FAILED" and status != 1:
            verdict, error = "CRASH", "exit status contradicts the report"
    else:
        verdict = "CRASH" if status == 3 else "ERROR"
        lines = [m for m in map(ERROR_LINE.search, stderr.splitlines()) if m]
        if lines:
            error, message = lines[-1].group(1), lines[-1].group(2)
        else:
            error, message = "unknown", stderr.strip()[-300:]
    warned = [line.strip() for line in stderr.splitlines() if "Warning" in line]
    return Run(model, seed, samples, status, verdict, failing, error, message, seconds, warned)


def seed_list(text: str) -> list[int]:
    """"0-9" or "0,3,5" or "2"."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def table(rows: list[list[str]], head: list[str], markdown: bool) -> str:
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    if markdown:
        fmt = "| " + " | ".join(f"{{:{w}}}" for w in widths) + " |"
        lines = [fmt.format(*head), "|" + "|".join("-" * (w + 2) for w in widths) + "|"]
    else:
        fmt = "  ".join(f"{{:{w}}}" for w in widths)
        lines = [fmt.format(*head)]
    return "\n".join(lines + [fmt.format(*r) for r in rows])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=seed_list, default=seed_list("0-9"),
                        help="seeds, e.g. 0-9 or 0,3,5 (default 0-9)")
    parser.add_argument("--samples", type=int, nargs="+", default=[5, 20],
                        help="sample counts (default 5 20)")
    parser.add_argument("--models", nargs="+", default=None,
                        help="only these models, in this order (names as --list prints them, "
                             "[published] included)")
    parser.add_argument("--list", action="store_true", help="print the models and their arguments")
    parser.add_argument("--markdown", action="store_true", help="tables in Markdown")
    parser.add_argument("--quiet", action="store_true", help="only the summary, not a row per run")
    parser.add_argument("--json", default=None, help="write every run here (rewritten after each)")
    args = parser.parse_args(argv)
    chosen = models()
    if args.models:
        unknown = set(args.models) - {m.name for m in chosen}
        if unknown:
            parser.error(f"unknown models {sorted(unknown)}")
        by_name = {m.name: m for m in chosen}
        chosen = [by_name[name] for name in dict.fromkeys(args.models)]      # in the order given
    if args.list:
        for m in chosen:
            print(f"{m.name:34s} {'valid' if m.valid else 'published'}  {' '.join(m.args)}")
        return 0
    runs: list[Run] = []
    start = time.perf_counter()
    for model in chosen:
        for samples in args.samples:
            for seed in args.seeds:
                run = run_one(model, seed, samples)
                runs.append(run)
                if args.json:                        # after every run: a sweep cut short keeps its rows
                    write_json(args.json, runs)
                if not args.quiet:
                    print(f"{model.name:34s} seed {seed:2d} samples {samples:3d}  exit {run.status}  "
                          f"{run.verdict:6s} {','.join(run.failing) or '-':24s} {run.error or '-':24s} "
                          f"{run.seconds:6.1f} s", flush=True)
    total = time.perf_counter() - start
    summary = []
    for model in chosen:
        mine = [r for r in runs if r.model is model]
        count = {v: sum(r.verdict == v for r in mine) for v in ("PASSED", "FAILED", "ERROR", "CRASH")}
        failing = sorted({k for r in mine for k in r.failing})
        errors = sorted({r.error for r in mine if r.error})
        summary.append([model.name, "valid" if model.valid else "published", str(len(mine)),
                        *(str(count[v]) for v in ("PASSED", "FAILED", "ERROR", "CRASH")),
                        ",".join(failing) or "-", ",".join(errors) or "-",
                        f"{sum(r.seconds for r in mine):.0f}"])
    print()
    print(f"check sweep: {len(runs)} runs, seeds {args.seeds[0]}-{args.seeds[-1]} "
          f"({len(args.seeds)}), samples {args.samples}, {total:.0f} s")
    print(table(summary, ["model", "kind", "runs", "passed", "failed", "error", "crash",
                          "failing properties", "error class", "s"], args.markdown))
    bad = [r for r in runs if r.verdict == "CRASH" or (r.model.valid and r.verdict == "FAILED")]
    typed = [r for r in runs if r.verdict == "ERROR"]
    reasons = {}
    for r in typed:
        reasons.setdefault((r.model.name, r.error, r.message), []).append(f"seed {r.seed}/{r.samples}")
    if reasons:
        print("\ntyped errors (exit 2):")
        for (name, error, message), where in reasons.items():
            print(f"  {name} ({', '.join(where)}): {error}: {message}")
    warned: dict = {}
    for r in runs:
        for line in r.warnings:
            warned.setdefault((r.model.name, line[:300]), []).append(f"seed {r.seed}/{r.samples}")
    if warned:                   # e.g. a compiled library that could not be built: CasADi's VM instead
        print("\nwarnings (stderr):")
        for (name, line), where in warned.items():
            print(f"  {name} ({', '.join(where)}): {line}")
    for r in bad:
        print(f"\nBAD {r.model.name} seed {r.seed} samples {r.samples}: exit {r.status} {r.verdict} "
              f"{','.join(r.failing)} {r.error} {r.message}")
    return 1 if bad else 0


def write_json(path: str, runs: list[Run]) -> None:
    Path(path).write_text(json.dumps(
        [{"model": r.model.name, "valid": r.model.valid, "seed": r.seed, "samples": r.samples,
          "exit": r.status, "verdict": r.verdict, "failing": r.failing, "error": r.error,
          "message": r.message, "seconds": r.seconds, "warnings": r.warnings} for r in runs], indent=1))


if __name__ == "__main__":
    sys.exit(main())
