"""The package as a user gets it from a wheel, not from the source tree.

CI installs in editable mode, which imports the working tree and so hides
whatever a wheel leaves out (a sub-package missing from the discovery, a
data file missing from ``package_data``). This test builds the wheel,
installs it into a fresh virtual environment and runs the commands a user
runs first: ``check``, a short ``run`` and ``export --controller ... --check``,
from a directory outside the repository so that nothing of the source tree
is importable.

It takes about a minute (the wheel's dependencies are installed from pip's
cache, which the editable install filled), so the suite skips it and
``.ci/run`` runs it with ``PRR_DYN_WHEEL_TEST=1``.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.skipif(
    os.environ.get("PRR_DYN_WHEEL_TEST") != "1",
    reason="builds a wheel and a virtual environment (about a minute): .ci/run runs it "
           "with PRR_DYN_WHEEL_TEST=1")


def _run(cmd: list[str], cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    out = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, f"{' '.join(map(str, cmd))} exited {out.returncode}:\n{out.stdout}\n{out.stderr}"
    return out


@pytest.fixture(scope="module")
def wheel_env(tmp_path_factory) -> tuple[Path, dict]:
    """A fresh venv with the wheel of this tree installed; returns (bin, env)."""
    tmp = tmp_path_factory.mktemp("wheel")
    dist = tmp / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist), str(ROOT)], cwd=tmp)
    wheels = list(dist.glob("prr_dyn-*.whl"))
    assert len(wheels) == 1, wheels
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=True)
    bin_dir = env_dir / "bin"
    _run([str(bin_dir / "python"), "-m", "pip", "install", "-q", "--no-compile",
          "--disable-pip-version-check", str(wheels[0])], cwd=tmp)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PATH"] = f"{bin_dir}{os.pathsep}{env['PATH']}"
    return bin_dir, env


def test_wheel_holds_every_package_of_the_tree(wheel_env, tmp_path):
    bin_dir, env = wheel_env
    # Every folder of the tree with an __init__.py, under its import name.
    expected = set()
    for name, folder in {"prr_dyn": "prr_dyn", "prr_dyn.control": "control", "prr_dyn.urdf": "urdf"}.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            expected.add(".".join((name, *rel)))
    code = ("import importlib, json, sys; names = json.loads(sys.argv[1]); "
            "mods = [importlib.import_module(n) for n in names]; "
            "print(json.dumps([m.__file__ for m in mods]))")
    out = _run([str(bin_dir / "python"), "-c", code, json.dumps(sorted(expected))], cwd=tmp_path, env=env)
    files = json.loads(out.stdout)
    assert all(str(ROOT) not in f for f in files), "imported from the source tree, not the wheel"


def test_wheel_check_run_export(wheel_env, tmp_path):
    bin_dir, env = wheel_env
    cli = str(bin_dir / "prr-dyn")
    out = _run([cli, "check", "--samples", "5"], cwd=tmp_path, env=env)
    assert "PASSED" in out.stdout
    out = _run([cli, "run", "ch4-line", "--controller", "pid", "--out", str(tmp_path / "run"), "--json"],
               cwd=tmp_path, env=env)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics, "run wrote an empty metrics.json"
    _run([cli, "export", "prr", "--controller", "pid", "--out", str(tmp_path / "law"), "--samples", "50",
          "--check"], cwd=tmp_path, env=env)
    assert any((tmp_path / "law").glob("*.c"))
