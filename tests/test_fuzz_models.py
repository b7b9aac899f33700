"""Malformed variants of the built-in model files end cleanly.

Each mutated model (prr_dyn.testing.mutations: attributes removed, numbers
replaced by NaN, inf, huge, negative or zero values, names swapped or
duplicated, elements duplicated or removed, YAML entries changed) is loaded
and checked in a child process under a time limit (prr_dyn.testing.sandbox:
a hang inside compiled code cannot be interrupted in-process). It must end
in success with every output finite, or in a typed PrrDynError whose
message names an element of the files: never a traceback, a NaN, a hang or
a crash. Examples are derandomized (reproducible in CI, no database);
scripts/fuzz_models.py runs many more.
"""
from __future__ import annotations

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from prr_dyn.testing.mutations import cases
from prr_dyn.testing.sandbox import run_cases

#: Cases per hypothesis example; all run in one child process (whose start,
#: ~1.5 s for pinocchio and yourdfpy, dominates a case's ~30 ms).
BATCH = 60

#: Per case (s): the slowest case measured 2.7 s on the loaded 2-core machine.
CASE_TIMEOUT = 10.0


def describe(case, outcome) -> str:
    labels = "; ".join(case.render()[2])
    return f"{outcome.kind} {outcome.error or ''} on {case.base}: {labels}\n    {outcome.message}\n    {outcome.detail}"


@settings(derandomize=True, database=None, max_examples=4, deadline=None,
          phases=[Phase.explicit, Phase.generate],
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.lists(cases(), min_size=BATCH, max_size=BATCH))
def test_mutated_models_end_in_success_or_a_named_typed_error(batch):
    batch = list(dict.fromkeys(batch))          # the first example repeats one case
    outcomes = run_cases([case.render()[:2] for case in batch], CASE_TIMEOUT)
    failures = [describe(c, o) for c, o in zip(batch, outcomes, strict=True) if o.failed]
    assert not failures, f"{len(failures)} of {len(batch)} cases failed:\n" + "\n".join(failures)


def test_harness_attributes_hangs_and_crashes_to_their_case():
    """The harness itself: a hang the in-child timer cannot stop (signal
    blocked, as inside compiled code), a hang in Python and a crash, each
    between normal cases, are each blamed on their own case, and the cases
    after them still run."""
    files = [(text, None) for text in ("fine", "hang in compiled code", "fine", "crash",
                                       "hang in python", "fine")]
    outcomes = run_cases(files, case_timeout=0.5, target="prr_dyn.testing.sandbox:misbehave")
    assert [o.kind for o in outcomes] == ["ok", "hang", "ok", "crash", "hang", "ok"]
    assert "child killed" in outcomes[1].detail and "confirmed alone" in outcomes[1].detail
    assert "in-process timer" in outcomes[4].detail
