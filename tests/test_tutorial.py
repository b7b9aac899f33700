"""docs/your-mechanism.md runs as written: its code blocks, in order, in an
empty directory (file blocks written, shell blocks through bash, Python
blocks in one namespace).

A block marked ``<!-- file: NAME -->`` is written to NAME. Every shell
command must exit with status 0 (bash -e).

The tutorial's mechanism is new to the compile cache, so a cold run compiles
its model, step and loop libraries (about a minute on 2 cores). To keep the
suite's time small this test uses a cache that outlives the session,
``$PRR_DYN_TUTORIAL_CACHE`` or ``tutorial/`` under the user's default cache
(entries are keyed by a hash of the model and the code, so they are rebuilt
whenever either changes); the rest of the suite keeps its private cache.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "your-mechanism.md"
BLOCK = re.compile(r"(?:<!-- (?P<tag>[^>]*?) -->\n)?```(?P<lang>\w+)\n(?P<body>.*?)^```$", re.S | re.M)


def blocks(text: str) -> list[tuple[str, str, str]]:
    """(tag, language, body) of every fenced block, in order."""
    return [(m["tag"] or "", m["lang"], m["body"]) for m in BLOCK.finditer(text)]


def tutorial_cache() -> str:
    if os.environ.get("PRR_DYN_TUTORIAL_CACHE"):
        return os.environ["PRR_DYN_TUTORIAL_CACHE"]
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "prr_dyn", "tutorial")


def exp_as_bandwidth(directory: Path) -> float:
    """The bandwidth (rad/s) step 7 wrote for ``as`` into the tutorial's experiment file."""
    doc = __import__("yaml").safe_load((directory / "rpr3-triangle.yaml").read_text())
    return doc["controllers"]["as"]["bandwidth"]


def test_blocks_are_found():
    found = blocks(PAGE.read_text())
    langs = [lang for _, lang, _ in found]
    assert langs.count("sh") >= 5 and langs.count("python") >= 3
    assert [t for t, _, _ in found if t.startswith("file:")] == ["file: rpr3.urdf", "file: rpr3-triangle.yaml"]


def test_tutorial_runs(tmp_path, monkeypatch):
    monkeypatch.setenv("PRR_DYN_CACHE", tutorial_cache())
    monkeypatch.chdir(tmp_path)
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ["PATH"]]))
    namespace: dict = {"__name__": "tutorial"}
    for tag, lang, body in blocks(PAGE.read_text()):
        if tag.startswith("file:"):
            Path(tag.split(":", 1)[1].strip()).write_text(body)
        elif lang == "sh":
            proc = subprocess.run(["bash", "-e", "-c", body], cwd=tmp_path, env=env, text=True,
                                  capture_output=True, timeout=600)
            assert proc.returncode == 0, f"{body}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"
        elif lang == "python":
            exec(compile(body, f"{PAGE.name} block", "exec"), namespace)
        else:
            pytest.fail(f"a {lang} block without a file name: the test cannot run it")
    # what the blocks made
    assert (tmp_path / "runs" / "as" / "metrics.json").is_file()
    assert (tmp_path / "rpr3_c" / "rpr3_dyn.h").is_file() and (tmp_path / "rpr3.xml").is_file()
    # the exported A-S law carries the tuned bandwidth of the experiment file
    assert f"options bandwidth={exp_as_bandwidth(tmp_path)}" in (tmp_path / "rpr3_as" / "README.md").read_text()
    exp = __import__("yaml").safe_load((tmp_path / "rpr3-triangle.yaml").read_text())
    assert set(exp["controllers"]) == {"pid", "ct", "sync", "as", "adaptive"}
    assert "<html" in (tmp_path / "rpr3-view.html").read_text()[:2000].lower()
