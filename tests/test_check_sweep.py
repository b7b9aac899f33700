"""scripts/check_sweep.py classifies each ``prr-dyn check`` run by the CLI's
exit-status contract (prr_dyn/cli.py) and fails the sweep on a crash or on
a valid model's FAILED check, not on a published file's typed error. The
CLI is replaced by stubs here: the sweep itself is run by hand
(docs/testing.md, "Check sweep")."""
from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("check_sweep", ROOT / "scripts" / "check_sweep.py")
sweep = importlib.util.module_from_spec(spec)
sys.modules["check_sweep"] = sweep           # its dataclasses resolve their annotations there
spec.loader.exec_module(sweep)

VALID = sweep.Model("m", ("m",), True)
PUBLISHED = sweep.Model("m [published]", ("m",), False)


def stub(status: int, out: dict | None = None, err: str = "", raises: Exception | None = None):
    def main(argv):
        if raises is not None:
            raise raises
        if out is not None:
            print(json.dumps(out))
        if err:
            print(err, file=sys.stderr)
        return status
    return main


@pytest.mark.parametrize("main, verdict, failing, error", [
    (stub(0, {"passed": True, "checks": {"a": True}}), "PASSED", [], ""),
    (stub(1, {"passed": False, "checks": {"a": True, "skew_fd_order": False}}), "FAILED", ["skew_fd_order"], ""),
    (stub(2, err="prr-dyn: error: ClosureError: loop 'x' does not close"), "ERROR", [], "ClosureError"),
    (stub(3, err="prr-dyn: internal error: ZeroDivisionError: boom (a bug)"), "CRASH", [], "ZeroDivisionError"),
    (stub(2, err="Traceback (most recent call last):\n  ...\nValueError: x"), "CRASH", [], "traceback"),
    (stub(0, raises=RuntimeError("escaped")), "CRASH", [], "RuntimeError"),
    (stub(0, {"passed": False, "checks": {"a": False}}), "CRASH", ["a"], "exit status contradicts the report"),
])
def test_run_is_classified_by_the_exit_contract(monkeypatch, main, verdict, failing, error):
    monkeypatch.setattr(sweep.cli, "main", main)
    run = sweep.run_one(VALID, 0, 5)
    assert (run.verdict, run.failing, run.error) == (verdict, failing, error)


@pytest.mark.parametrize("model, main, code", [
    (VALID, stub(0, {"passed": True, "checks": {}}), 0),
    (VALID, stub(1, {"passed": False, "checks": {"a": False}}), 1),     # a valid model never fails
    (PUBLISHED, stub(1, {"passed": False, "checks": {"a": False}}), 0),
    (PUBLISHED, stub(2, err="prr-dyn: error: MobilityError: x"), 0),    # a typed refusal is a result
    (PUBLISHED, stub(3, err="prr-dyn: internal error: KeyError: 'x'"), 1),
])
def test_sweep_exit_status(monkeypatch, capsys, model, main, code):
    monkeypatch.setattr(sweep.cli, "main", main)
    monkeypatch.setattr(sweep, "models", lambda: [model])
    assert sweep.main(["--seeds", "0-1", "--samples", "5", "--quiet"]) == code
    assert "check sweep: 2 runs" in capsys.readouterr().out


def test_warnings_are_kept(monkeypatch, capsys):
    """A warning on stderr (the compiled library replaced by CasADi's VM) is listed, not swallowed."""
    line = "RuntimeWarning: prr_dyn: building or loading the compiled library failed: x"
    monkeypatch.setattr(sweep.cli, "main", stub(0, {"passed": True, "checks": {}}, err=line))
    assert sweep.run_one(VALID, 0, 5).warnings == [line]
    monkeypatch.setattr(sweep, "models", lambda: [VALID])
    assert sweep.main(["--seeds", "0", "--samples", "5", "--quiet"]) == 0
    assert line in capsys.readouterr().out


def test_seed_list():
    assert sweep.seed_list("0-3") == [0, 1, 2, 3]
    assert sweep.seed_list("2,5-6") == [2, 5, 6]


def test_every_collection_model_is_swept():
    """Each model of the index with its side file, and its published file where a completion exists."""
    names = {m.name for m in sweep.models()}
    index = sweep.yaml.safe_load((sweep.ROOT / "index.yaml").read_text())
    assert set(index) <= names and "kangaroo_like_2legs [published]" in names
    assert all(m.valid == ("[published]" not in m.name) for m in sweep.models())
