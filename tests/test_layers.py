"""The layers contract of pyproject.toml holds (import-linter,
prr_dyn/testing/layers.py), and it would catch a breach: a function-level
import of a higher layer, injected into a copy of the sources, in
``prr_dyn/`` and in ``control/`` (installed as ``prr_dyn.control`` from its
own folder, so this also shows that folder is read)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("importlinter", reason="import-linter is not installed (the test extra)")

ROOT = Path(__file__).resolve().parent.parent


def _lint(*args: str) -> subprocess.CompletedProcess:
    # a wide console: import-linter (rich) wraps the report at the width
    env = dict(os.environ, COLUMNS="250", NO_COLOR="1")
    return subprocess.run([sys.executable, "-m", "prr_dyn.testing.layers", *args], capture_output=True,
                          text=True, env=env, timeout=120, cwd=ROOT)


def test_layers_contract_is_kept():
    out = _lint()
    assert out.returncode == 0, out.stdout + out.stderr
    assert "prr-dyn layers KEPT" in out.stdout
    assert "Contracts: 1 kept, 0 broken." in out.stdout


def _inject(path: Path, anchor: str, code: str) -> None:
    text = path.read_text()
    assert text.count(anchor) == 1, (path, anchor)
    path.write_text(text.replace(anchor, anchor + code))


def test_an_upward_import_breaks_the_contract(tmp_path):
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for folder in ("prr_dyn", "control", "urdf"):
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=ignore)
    # the model layer reaching the simulation layer, hidden in a function
    _inject(tmp_path / "prr_dyn" / "model" / "state.py", "from __future__ import annotations\n",
            "\n\ndef _hidden():\n    from prr_dyn.simulation import runner\n    return runner\n")
    # a controller reaching the sweep layer
    _inject(tmp_path / "control" / "pid.py", "from __future__ import annotations\n",
            "\n\ndef _hidden():\n    from prr_dyn.sweep import spec\n    return spec\n")
    out = _lint("--folder", f"prr_dyn={tmp_path / 'prr_dyn'}", "--folder",
                f"prr_dyn.control={tmp_path / 'control'}", "--folder", f"prr_dyn.urdf={tmp_path / 'urdf'}")
    report = out.stdout
    assert out.returncode == 1, report + out.stderr
    assert "prr-dyn layers BROKEN" in report
    assert "prr_dyn.model is not allowed to import prr_dyn.simulation" in report
    assert "prr_dyn.model.state -> prr_dyn.simulation.runner" in report
    assert "prr_dyn.control is not allowed to import prr_dyn.sweep" in report
    assert "prr_dyn.control.pid -> prr_dyn.sweep.spec" in report
