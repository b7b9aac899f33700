"""The ``prr-dyn`` command line.

``prr-dyn check [MODEL] [--yaml FILE] [--samples N] [--seed S] [--json] [--allow-outside-limits]``
    Sample consistent states around the neutral configuration, run the
    property suite (:mod:`prr_dyn.model.properties`) and print each residual beside
    its threshold. Exit status 0 if every check passes, 1 if one fails, 2 on
    bad input (one line on stderr naming the cause, no traceback).

``prr-dyn export [MODEL] --out DIR [--yaml FILE] [--compile]``
    Write C sources and header, ``.casadi`` files and a README of the
    symbolic model (:mod:`prr_dyn.symbolic.export`).

``prr-dyn export [MODEL] --controller NAME --out DIR [--experiment EXP] [--set NAME=VALUE ...] [--check]``
    Write self-contained C of one controller sample and a harness that
    replays the run ``prr-dyn run EXP --controller NAME [--set ...]`` makes
    (:mod:`prr_dyn.interop.controller_export`, :mod:`prr_dyn.control.deploy`).

``prr-dyn run EXPERIMENT [--controller NAME] [--payload] [--out DIR] [--json] [--no-animation]``
    Simulate an experiment, a preset or an experiment file (YAML,
    docs/experiments.md), on any mechanism (:mod:`prr_dyn.simulation.runner`);
    the outputs include ``animation.html``, the motion in 3D.

``prr-dyn tune EXPERIMENT [--controllers NAME ...] [--quick] [--json]``
    The one tuning protocol on an experiment's path (:mod:`prr_dyn.simulation.tuning`).

``prr-dyn reproduce [--out DIR] [--runs N] [--quick]``
    Every thesis experiment implemented so far, one report, its claims
    judged over N runs (:mod:`prr_dyn.thesis.reproduce`).

``prr-dyn view [MODEL] [--yaml FILE] [--out FILE.html]``
    One self-contained HTML page with the assembled mechanism in 3D:
    actuated joints, loop closures, task frame (:mod:`prr_dyn.simulation.view`,
    docs/viewer.md).

``prr-dyn sweep SPEC.yaml --out DIR [--scheduler ADDRESS] [--json]``
    A grid or random draw of runs on Dask, a tidy table and plots
    (:mod:`prr_dyn.sweep`, docs/sweeps.md).

MODEL is a built-in name (``prr``, ``five_bar``, ``five_bar_yaml``, ``stewart``,
``delta``) or a URDF path; default ``prr``. ``check`` and ``export`` refuse a
model that assembles only with joints outside their limits unless
``--allow-outside-limits``; for ``run``, ``tune`` and ``sweep`` that is the
key ``allow_outside_limits: true`` of the experiment file or of the model's
Extended-URDF YAML side file.

Exit status, every command:

* **0** the command ran. A verdict is a result: a claim of ``reproduce``
  that "fails" or is "not distinguishable", a sweep whose runs fail, are
  still exit 0.
* **1** a check ran and failed: ``check``'s property suite (the report
  says which property), or the replay of ``export --controller ... --check``.
* **2** bad input: a wrong argument or option (argparse's usage line and
  message), or a typed error (:class:`prr_dyn.errors.PrrDynError`: a model,
  experiment or sweep file, a value, an unreachable pose, a closure that
  fails, ...) or an output path that cannot be written (:class:`OSError`).
  stderr then holds one line ``prr-dyn: error: <class>: <message>`` naming
  the cause; no traceback.
* **3** an internal error: any other exception is a bug of prr-dyn, never
  the user's input. One line ``prr-dyn: internal error: ...`` on stderr
  asks to report it (with ``PRR_DYN_TRACEBACK=1`` the traceback follows).

``scripts/fuzz_cli.py`` checks this contract on random command lines and
mutated input files.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import traceback

from prr_dyn import progress
from prr_dyn.errors import PrrDynError

#: Seconds before ``prr-dyn check`` reports its stages (a short check prints no progress).
CHECK_DELAY = progress.INTERVAL / 5
#: Seconds of silence before any command's first progress line off a terminal
#: (then one at least every ``progress.INTERVAL`` s: no silence beyond 15 s).
COMMAND_DELAY = 1.2 * progress.INTERVAL


def _check(args) -> int:
    from prr_dyn.model import properties
    from prr_dyn.model.mechanism import load

    properties.check_arguments(args.samples, args.seed)     # before the load: it may take seconds
    # off a terminal: a line per stage once the check has run CHECK_DELAY s
    with progress.activity("check", delay=CHECK_DELAY) as task:
        task.stage(f"loading {args.model}")
        mech = load(args.model, args.yaml, allow_outside_limits=args.allow_outside_limits)
        task.stage(f"property suite, {args.samples} samples")
        report = properties.run(mech, samples=args.samples, seed=args.seed)
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print(f"{mech!r}")
        for line in mech.load_report.lines():
            print(f"load: {line}")
        rejected = (f"rejected {report.rejected_samples}: "
                    f"{properties.format_reasons(report.rejected_reasons)}" if report.rejected_samples
                    else "rejected 0")
        print(f"samples: {report.samples} consistent states ({rejected}), seed {args.seed}")
        print(f"{'property':36s} {'value':>24s} {'threshold':>16s}  result")
        verdicts = report.verdicts()
        for key, bound in report.thresholds.items():
            value = report.values[key]
            if key == "skew_fd_order" and value is None:
                shown, limit = "exact differences", f">= {bound:g}"
            elif key == "skew_fd_order":              # the median [range]; every sample >= bound
                lo, hi = report.values["skew_fd_order_range"]
                shown, limit = f"{value:.3f} [{lo:.2f}, {hi:.2f}]", f">= {bound:g}"
            else:
                shown, limit = f"{value:.3e}", (f"> {bound:g}" if key == "min_eig_H" else f"<= {bound:.0e}")
            print(f"{key:36s} {shown:>24s} {limit:>16s}  {'ok' if verdicts[key] else 'FAIL'}")
        print("PASSED" if report.passed else "FAILED")
    return EXIT_OK if report.passed else EXIT_CHECK_FAILED


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="prr-dyn", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    check = sub.add_parser("check", help="run the model property checks")
    check.add_argument("model", nargs="?", default="prr",
                       help="built-in name (prr, five_bar, five_bar_yaml, stewart, delta) or URDF path")
    check.add_argument("--yaml", default=None, help="Extended-URDF YAML side file")
    check.add_argument("--samples", type=int, default=50, help="number of random states (default 50)")
    check.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.add_argument("--allow-outside-limits", action="store_true",
                       help="accept an assembly with joints outside their URDF limits (the load report lists them)")
    check.set_defaults(func=_check)
    from prr_dyn.symbolic.export import add_subparser as add_export
    add_export(sub)     # prr-dyn export [MODEL] --out DIR (prr_dyn/symbolic/export.py)
    from prr_dyn.interop.controller_export import extend_export_parser
    extend_export_parser(sub.choices["export"])   # ... --controller NAME (a deployable controller)
    from prr_dyn.simulation.runner import add_subparser as add_run
    add_run(sub)        # prr-dyn run EXPERIMENT [--controller NAME] ... (prr_dyn/simulation/runner.py)
    from prr_dyn.simulation.tuning import add_subparser as add_tune
    add_tune(sub)       # prr-dyn tune EXPERIMENT [--controllers ...] (prr_dyn/simulation/tuning.py)
    from prr_dyn.thesis.reproduce import add_subparser as add_reproduce
    add_reproduce(sub)  # prr-dyn reproduce [--out DIR] (prr_dyn/thesis/reproduce.py)
    from prr_dyn.sweep import add_subparser as add_sweep
    add_sweep(sub)      # prr-dyn sweep SPEC.yaml --out DIR (prr_dyn/sweep/)
    from prr_dyn.simulation.view import add_subparser as add_view
    add_view(sub)       # prr-dyn view [MODEL] [--out FILE.html] (prr_dyn/simulation/view.py)
    return parser


#: Exit status of each outcome (module docstring).
EXIT_OK, EXIT_CHECK_FAILED, EXIT_BAD_INPUT, EXIT_INTERNAL_ERROR = 0, 1, 2, 3


def dispatch(argv=None) -> int:
    """Parse ``argv`` and run the command: the exit status of the module
    docstring for success, a failed check and bad input (argparse exits
    with 2 itself, by :class:`SystemExit`). Any other exception propagates:
    it is a bug (:func:`main` turns it into exit status 3)."""
    args = build_parser().parse_args(argv)
    try:
        # off a terminal, a line at least every progress.INTERVAL s whatever the
        # command does (a compile, one long step), the first after COMMAND_DELAY s
        # (a quick command, or a quick error, prints nothing); the command's own
        # progress lines take precedence
        with progress.activity(args.command, delay=COMMAND_DELAY):
            return args.func(args)
    except PrrDynError as exc:
        print(f"prr-dyn: error: {type(exc).__name__}: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:            # an output directory that cannot be written, a full disk
        print(f"prr-dyn: error: {type(exc).__name__}: {one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (a multi-line message, e.g. a YAML
    parser's with its context, joined by " | ")."""
    return " | ".join(line.strip() for line in str(exc).splitlines() if line.strip())


def main(argv=None) -> int:
    """The ``prr-dyn`` entry point: :func:`dispatch`, with the last-resort
    handler of exit status 3 (module docstring)."""
    try:
        return dispatch(argv)
    except Exception as exc:          # a bug, never bad input: every input error is typed
        print(f"prr-dyn: internal error: {type(exc).__name__}: {one_line(exc)} (a bug of prr-dyn: "
              "please report it with the command line)", file=sys.stderr)
        if os.environ.get("PRR_DYN_TRACEBACK"):
            traceback.print_exc()
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
