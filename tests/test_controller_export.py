"""prr-dyn export --controller: self-contained C of one controller sample,
compiled and replayed against the Python reference by its own harness."""
from __future__ import annotations

import re
import shutil
import subprocess

import pytest

from prr_dyn import cli
from prr_dyn.control.laws import deploy
from prr_dyn.symbolic.build import find_compiler

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def test_exported_as_controller_replays_the_python_run(tmp_path, capsys):
    """A-S (the estimator, three closure solves per sample): the harness
    forms the initial state in C and matches the recorded Python forces per
    sample to 1e-12 relative (the module's TOLERANCE: order of
    floating-point operations only) and fails on a run whose forces were
    changed by 1e-9."""
    out = tmp_path / "as"
    assert cli.main(["export", "prr", "--controller", "as", "--out", str(out), "--samples", "120"]) == 0
    sources = [p.read_text() for p in out.glob("*.c")]
    assert not any(re.search(r"\b(malloc|calloc|realloc|free)\s*\(", s) for s in sources)
    assert not any("#include <casadi" in s for s in sources)
    header = (out / "prr_as_controller.h").read_text()
    for entry in ("theta 3x1", "Q 3x3 col-major", "Jp 3x3 col-major", "kr 3x3 col-major (N s/m",
                  "force_limit 3x1 (N | N m)"):
        assert entry in header, entry
    status, text = deploy.build_and_check(out)
    print(text)
    assert status == 0, text
    err = float(re.search(r"max_relative_error (\S+)", text).group(1))
    assert err <= deploy.TOLERANCE
    assert "samples 120" in text and "model_faults 0" in text
    # the C init from the first reading is the Python reset's state
    assert float(re.search(r"init_max_relative_error (\S+)", text).group(1)) <= deploy.TOLERANCE
    # the same binary on a run whose last force column is off by 1e-9 relative
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    lines = (bad / "run.csv").read_text().splitlines()
    cells = lines[50].split(",")
    cells[-1] = repr(float(cells[-1]) * (1 + 1e-9) + 1e-9)
    lines[50] = ",".join(cells)
    (bad / "run.csv").write_text("\n".join(lines) + "\n")
    r = subprocess.run([str(out / "harness"), str(bad)], capture_output=True, text=True)
    assert r.returncode == 1, r.stdout
    assert "worst_sample 49" in r.stdout


def test_export_unknown_controller_is_a_typed_error(tmp_path, capsys):
    assert cli.main(["export", "prr", "--controller", "nope", "--out", str(tmp_path / "x")]) == 2
    assert "unknown controller 'nope'" in capsys.readouterr().err
