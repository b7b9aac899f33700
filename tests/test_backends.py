"""The two back ends of the model queries (prr_dyn.model.backend): the
compiled library and Pinocchio give the same State, the same dynamics and
the same typed errors."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import prr_dyn
from prr_dyn import errors
from prr_dyn.model import closure, properties
from prr_dyn.symbolic import build, queries

ATTRIBUTES = ("q_a", "v_a", "q", "v", "K", "Kdot", "T", "Tdot", "M", "C_tree", "g_tree",
              "H", "C", "G", "singularity")

#: Agreement of the back ends, relative to the largest entry. Both closures
#: stop at max|Φ| ≤ 1e-14·max(1, L); q then differs by that over σ_min of the
#: homogenized K_p (≥ 0.05 at the sampled states: ≲ 1e-13), and every other
#: quantity by the round-off of differently ordered float operations times
#: the condition of the K_p solves (≲ 1e2 here): measured ≤ 3e-14 on the
#: P-R-R and 9e-15 on the five-bar, so 1e-12 is round-off with a 30x margin.
RTOL = 1e-12


def close(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and np.abs(a - b).max(initial=0.0) <= RTOL * max(np.abs(b).max(initial=0.0), 1e-300)


@pytest.fixture(scope="module", params=["prr", "five_bar"])
def sampled(request):
    mech = prr_dyn.load(request.param)
    states, _ = properties.sample_states(mech, 8, seed=5)
    return mech, states


def test_compiled_is_the_default(sampled):
    mech, states = sampled
    assert mech.state(states[0].q_a).backend in ("compiled", "vm")
    assert mech.state(states[0].q_a, backend="pinocchio").backend == "pinocchio"


def test_backends_agree(sampled):
    """Every State attribute and every dynamics function, cold start (from
    the neutral configuration) and warm start, at random states."""
    mech, states = sampled
    rng = np.random.default_rng(0)
    for s in states:
        for guess in (None, s.q):
            a = mech.state(s.q_a, s.v_a, guess, backend="compiled")
            b = mech.state(s.q_a, s.v_a, guess, backend="pinocchio")
            for name in ATTRIBUTES:
                assert close(getattr(a, name), getattr(b, name)), name
            tau, qdd = rng.normal(size=mech.n) * np.abs(b.G).max(), rng.normal(size=mech.n)
            assert close(prr_dyn.forward_dynamics(a, tau), prr_dyn.forward_dynamics(b, tau))
            assert close(prr_dyn.inverse_dynamics(a, qdd), prr_dyn.inverse_dynamics(b, qdd))
            assert close(prr_dyn.bias_force(a), prr_dyn.bias_force(b))


def test_states_own_their_arrays(sampled):
    """The library's buffers are reused: a State keeps copies."""
    mech, states = sampled
    a = mech.state(states[0].q_a, states[0].v_a)
    H, q = a.H.copy(), a.q.copy()
    mech.state(states[1].q_a, states[1].v_a)
    np.testing.assert_array_equal(a.H, H)
    np.testing.assert_array_equal(a.q, q)


def test_regularity_bound_is_a_lower_bound(sampled):
    """λ ≤ log μ (prr_dyn.symbolic.queries), so skipping the SVD where λ
    clears the threshold never accepts a state the SVD rejects."""
    mech, states = sampled
    at = mech._queries.fast["at"]
    for s in states:
        lam = at(s.q, s.v_a)[-1][1]
        assert lam <= np.log(s.singularity)


def test_singular_configuration_same_on_both(sampled, monkeypatch):
    """A threshold just above / below a state's μ: both back ends raise the
    same SingularConfiguration, or both accept (the exact check decides)."""
    mech, states = sampled
    s = states[0]
    mu = mech.state(s.q_a, backend="pinocchio").singularity
    monkeypatch.setattr(closure, "SINGULARITY_THRESHOLD", 1.01 * mu)
    msgs = []
    for backend in ("compiled", "pinocchio"):
        with pytest.raises(errors.SingularConfiguration) as info:
            mech.state(s.q_a, backend=backend)
        msgs.append(str(info.value))
    assert msgs[0] == msgs[1]
    monkeypatch.setattr(closure, "SINGULARITY_THRESHOLD", 0.99 * mu)
    assert mech.state(s.q_a).singularity == pytest.approx(mu, rel=RTOL)


def test_newton_miss_falls_back_to_the_reference_solve(sampled, monkeypatch):
    """Where the compiled Newton reports no convergence, Pinocchio's solve
    (with backtracking) decides: same State, or its ClosureError."""
    mech, states = sampled
    cq = mech._queries
    evaluate = cq._state_eval

    def missed():
        evaluate()
        cq._state_out[-1][1] = 0.0              # the converged flag

    monkeypatch.setattr(cq, "_state_eval", missed)
    calls, solve = [], closure.solve
    monkeypatch.setattr(closure, "solve", lambda *a, **k: calls.append(1) or solve(*a, **k))
    s = states[2]
    a = mech.state(s.q_a, s.v_a)
    assert calls == [1]
    b = mech.state(s.q_a, s.v_a, backend="pinocchio")
    assert all(close(getattr(a, k), getattr(b, k)) for k in ATTRIBUTES)


BAD_INPUTS = [
    (([-1.2, 1.2],), {}, errors.ClosureError),                 # the loop cannot close
    (([np.nan, 0.0],), {}, errors.InputValueError),
    (([0.0, 0.0], [np.inf, 0.0]), {}, errors.InputValueError),
    (([0.0, 0.0, 0.0],), {}, errors.InputValueError),
    (("not a vector",), {}, errors.InputValueError),
    (([0.0, 0.0], [[0.0, 0.0]]), {}, errors.InputValueError),  # (1, 2) would broadcast
    (([0.0, 0.0],), {"q_guess": np.zeros(3)}, errors.InputValueError),
]


@pytest.mark.parametrize("args, kwargs, error", BAD_INPUTS)
def test_same_typed_errors(five_bar, args, kwargs, error):
    msgs = []
    for backend in ("compiled", "pinocchio"):
        with pytest.raises(error) as info:
            five_bar.state(*args, backend=backend, **kwargs)
        msgs.append(str(info.value))
    assert msgs[0] == msgs[1]


@pytest.mark.parametrize("v_a, call", [
    ([0.0, 0.0], lambda s: prr_dyn.forward_dynamics(s, [np.inf, 0.0])),
    ([0.0, 0.0], lambda s: prr_dyn.inverse_dynamics(s, np.zeros((2, 2)))),
    ([1e300, 0.0], lambda s: prr_dyn.forward_dynamics(s, [0.0, 0.0])),   # C q̇ overflows
])
def test_same_dynamics_errors(five_bar, v_a, call):
    msgs = []
    for backend in ("compiled", "pinocchio"):
        with pytest.raises(errors.InputValueError) as info:
            call(five_bar.state([0.0, 0.0], v_a, backend=backend))
        msgs.append(str(info.value))
    assert msgs[0] == msgs[1]


def test_backend_default_per_mechanism():
    mech = prr_dyn.load("five_bar")
    mech.backend = "pinocchio"
    assert mech.state([0.0, 0.0]).backend == "pinocchio"
    assert prr_dyn.load("five_bar").state([0.0, 0.0]).backend != "pinocchio"
    with pytest.raises(errors.InputValueError, match="'casadi'"):
        mech.state([0.0, 0.0], backend="casadi")


def test_warm_cache_derives_nothing(five_bar, monkeypatch):
    """A second process (here: a second load) finds the library by its key
    and loads it without building a single symbolic function."""
    first = queries.load_queries(five_bar)
    monkeypatch.setattr(queries, "query_functions", lambda *a, **k: pytest.fail("rebuilt"))
    again = queries.load_queries(prr_dyn.load("five_bar"))
    assert again.library == first.library and first.backend == "compiled"


def test_without_compiler_vm_with_warning(monkeypatch):
    monkeypatch.setattr(build, "find_compiler", lambda: None)
    monkeypatch.setattr(build, "_warned_vm", False)      # one warning per process
    mech = prr_dyn.load("five_bar")
    with pytest.warns(RuntimeWarning, match="virtual machine"):
        a = mech.state([0.05, -0.02], [0.1, 0.3])
    b = mech.state([0.05, -0.02], [0.1, 0.3], backend="pinocchio")
    assert a.backend == "vm"
    assert all(close(getattr(a, k), getattr(b, k)) for k in ("q", "H", "C", "G", "Tdot"))


def test_model_layer_does_not_import_casadi():
    """Layering (prr_dyn.model.backend): importing prr_dyn and loading a
    mechanism pulls in neither CasADi nor the symbolic layer."""
    code = ("import sys, prr_dyn; prr_dyn.load('five_bar'); "
            "print(sorted(m for m in sys.modules if m == 'casadi' or m.startswith('prr_dyn.symbolic')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
