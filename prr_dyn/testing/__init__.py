"""Test tooling shipped with prr-dyn (not used by the library itself).

``mutations`` (malformed variants of the built-in model files, as
hypothesis strategies) and ``sandbox`` (each variant loaded and checked in
a child process under a time limit). Used by ``tests/test_fuzz_models.py``
and ``scripts/fuzz_models.py``; needs the ``test`` extra (hypothesis).
"""
