"""The named mutations of scripts/mutation_check.py still apply to the tree:
each snippet occurs exactly once in its file and each catching test exists.
A refactor that rewrites a mutated line would otherwise turn a mutation
into one that can no longer be applied, found only when the check is run
by hand."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _mutations():
    spec = importlib.util.spec_from_file_location("mutation_check", ROOT / "scripts" / "mutation_check.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["mutation_check"] = module            # dataclasses look their module up
    spec.loader.exec_module(module)
    return module.MUTATIONS


@pytest.mark.parametrize("m", _mutations(), ids=lambda m: m.name)
def test_mutation_applies_once_and_its_tests_exist(m):
    assert (ROOT / m.file).read_text().count(m.snippet) == 1
    assert m.tests
    for node in m.tests:
        path, _, name = node.partition("::")
        assert f"def {name.split('[')[0]}(" in (ROOT / path).read_text(), node
