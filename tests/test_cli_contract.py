"""The command-line contract (prr_dyn/cli.py): exit 0, 1 (check failed), 2 (bad
input, one line on stderr), never a traceback; ``check`` never crashes and
says why it rejected samples. The long fuzz run is scripts/fuzz_cli.py."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from prr_dyn import cli
from prr_dyn.errors import InputValueError, NonFiniteResultError
from prr_dyn.model import closure, properties
from prr_dyn.model.mechanism import Mechanism
from prr_dyn.testing import cli_fuzz

WL16 = Path(__file__).parent / "data" / "example_parallel_robots" / "wl16_like"


def test_compiled_closure_reports_a_nan_residual_as_not_converged(five_bar):
    """The compiled Newton's ``converged`` flag compared max|Φ| with the
    tolerance; max skips NaN, so a NaN residual (WL16-like's failed Newton
    at seed 0) counted as converged and its NaN K_p reached the SVD."""
    from prr_dyn.symbolic import reduced
    f = reduced.reduced_functions(five_bar).closure
    q_a = five_bar.neutral[five_bar.idx_qa]
    for i in five_bar.idx_p:                         # a NaN in one passive start coordinate
        guess = five_bar.neutral.copy()
        guess[i] = np.nan                            # the five-bar's nq = nv: q index = v index
        _, residual, converged = (np.asarray(x).ravel() for x in f(q_a, guess))
        assert not np.all(np.isfinite(residual))
        assert converged[0] == 0.0


def test_condition_of_a_non_finite_jacobian_is_a_typed_error(five_bar):
    K_p = np.full((3, five_bar.n_p), np.nan)
    with pytest.raises(NonFiniteResultError, match="K_p holds NaN"):
        closure.homogenized_inverse_condition(five_bar, K_p)


def test_check_counts_rejected_samples_by_reason(monkeypatch, capsys):
    """WL16-like at seed 0: most draws do not close (the draw that crashed
    ``check`` with 'SVD did not converge' on the compiled back end). On the
    Pinocchio back end (no compile in the suite) the same draws are
    rejected, each counted under its reason, in the text and in --json."""
    monkeypatch.setattr(Mechanism, "backend", "pinocchio")
    argv = ["check", str(WL16 / "robot.urdf"), "--yaml", str(WL16 / "robot.yaml"), "--samples", "1"]
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    line = next(line for line in text.splitlines() if line.startswith("samples:"))
    assert "closure failed" in line, line
    assert cli.main(argv + ["--json"]) == 0
    import json
    report = json.loads(capsys.readouterr().out)
    reasons = report["rejected_reasons"]
    assert reasons["closure failed"] > 0
    assert sum(reasons.values()) == report["rejected_samples"]
    assert f"rejected {report['rejected_samples']}: " in line


def test_rejection_reason_names_the_error_class():
    from prr_dyn.errors import ClosureError, InertiaError, SingularConfiguration
    assert properties.rejection_reason(ClosureError("x")) == "closure failed"
    assert properties.rejection_reason(SingularConfiguration("x")) == "near-singular"
    assert properties.rejection_reason(NonFiniteResultError("x")) == "non-finite"
    assert properties.rejection_reason(InertiaError("x")) == "InertiaError"


def test_an_escaping_exception_is_exit_3_with_one_line(monkeypatch, capsys):
    """The last-resort handler: a bug gives exit status 3 and one line, not a traceback."""
    def broken(args):
        raise ZeroDivisionError("boom")
    parser = cli.build_parser()
    parser._subparsers._group_actions[0].choices["check"].set_defaults(func=broken)
    monkeypatch.setattr(cli, "build_parser", lambda: parser)
    monkeypatch.delenv("PRR_DYN_TRACEBACK", raising=False)
    assert cli.main(["check", "five_bar"]) == cli.EXIT_INTERNAL_ERROR
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("prr-dyn: internal error: ZeroDivisionError: boom")


def test_bad_input_is_exit_2_with_one_line(capsys):
    assert cli.main(["check", "five_bar", "--samples", "0"]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["prr-dyn: error: InputValueError: samples must be a whole number >= 1, got 0"]


#: The derandomized slice of scripts/fuzz_cli.py: these many quick cases of
#: seed 0 of each command, in this process (no child: the suite's time budget).
SLICE = {"check": 4, "export": 4, "run": 2, "tune": 2, "sweep": 1}


@pytest.mark.parametrize("command", sorted(SLICE))
def test_fuzzed_commands_keep_the_contract(command):
    cases = cli_fuzz.draw(SLICE[command], seed=0, commands=(command,), quick=True)
    bad = []
    for case in cases:
        outcome = cli_fuzz.run_command(case.as_dict())
        if outcome.kind not in cli_fuzz.ACCEPTABLE:
            bad.append(f"{case.command} [{case.label}]: {outcome.kind} {outcome.error} "
                       f"{outcome.message}\n{outcome.detail}")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("value", ["x", [1, 2], {"k": 1}, None, 1e300])
def test_a_bandwidth_that_is_not_a_number_is_a_typed_error(value):
    """``--set bandwidth='"x"'`` reached float() and ended in a ValueError
    traceback; ``bandwidth=1e300`` in an OverflowError of the PID gains m ω³."""
    from prr_dyn.control.base import checked_bandwidth
    with pytest.raises(InputValueError, match="pid bandwidth must be > 0"):
        checked_bandwidth(value, "pid")


@pytest.mark.parametrize("value", ["x", {"k": 1}, [1, "x"], [[1, 2], [3]]])
def test_a_gain_that_is_not_numbers_is_a_typed_error(value):
    from prr_dyn.control.base import gain_vector
    with pytest.raises(InputValueError, match="gain kp must be a number or 2 numbers"):
        gain_vector(value, 2, "kp")
