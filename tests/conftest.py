"""Shared fixtures: the built-in mechanisms, two serial robots, a private
compile cache, mechanisms with edited masses, and the fine closed-loop runs
of the Lyapunov checks.

Helpers are handed to the tests as fixtures (no test module imports another
module of this directory), so the suite also runs under
``pytest --import-mode=importlib``.
"""
from __future__ import annotations

from importlib import metadata
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

import prr_dyn
from prr_dyn.model.mechanism import BUILTIN, builtin_path


@pytest.fixture(scope="session", autouse=True)
def private_compile_cache(tmp_path_factory):
    """Compiled libraries go to a temporary directory of this session
    (``$PRR_DYN_CACHE``, read by :func:`prr_dyn.cache.cache_dir`),
    never into the user's cache; subprocesses started by the tests inherit it.
    Each built-in mechanism is compiled once per session (~2 s each).
    ``$PRR_DYN_TEST_CACHE``, if set, names the directory instead: the
    mutation check (scripts/mutation_check.py) shares one cache over its
    runs (a library's cache name carries a hash of its generated source)."""
    import os
    shared = os.environ.get("PRR_DYN_TEST_CACHE")
    if shared:
        path = Path(shared)
    elif os.environ.get("PYTEST_XDIST_WORKER"):
        # pytest -n: the workers of one run share one cache (entries are written
        # under a temporary name and renamed, so concurrent writers are safe)
        path = tmp_path_factory.getbasetemp().parent / "prr_dyn_cache"
        path.mkdir(exist_ok=True)
    else:
        path = tmp_path_factory.mktemp("prr_dyn_cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PRR_DYN_CACHE", str(path))
        yield path


@pytest.fixture(scope="session")
def prr():
    return prr_dyn.load("prr")


@pytest.fixture(scope="session")
def five_bar():
    return prr_dyn.load("five_bar")


@pytest.fixture(scope="session")
def five_bar_yaml():
    return prr_dyn.load("five_bar_yaml")


@pytest.fixture(scope="session", params=["prr", "five_bar"])
def closed_chain(request):
    return prr_dyn.load(request.param)


# ---------------------------------------------------------------------------
# serial robots of example-robot-data
# ---------------------------------------------------------------------------

SERIAL_ROBOTS = {"ur5": "ur_description/urdf/ur5_robot.urdf",
                 "panda": "panda_description/urdf/panda.urdf"}


def example_robot_path(relative: str) -> Path:
    """A URDF of the example-robot-data wheel (data only, no Python module)."""
    root = Path(str(metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots")))
    return root / relative


@pytest.fixture(scope="session", params=list(SERIAL_ROBOTS))
def serial_robot(request):
    """UR5 and Panda as mechanisms without loops, every joint actuated."""
    path = example_robot_path(SERIAL_ROBOTS[request.param])
    tree = pin.buildModelFromUrdf(str(path))
    joints = [tree.names[j] for j in range(1, tree.njoints)]
    return prr_dyn.load(path, actuated=joints)


# ---------------------------------------------------------------------------
# a built-in mechanism with other masses, written as a URDF
# ---------------------------------------------------------------------------

def _edited_urdf(name: str, masses: dict, payload) -> bytes:
    root = etree.parse(str(builtin_path(BUILTIN[name][0])),
                       etree.XMLParser(resolve_entities=False, no_network=True)).getroot()
    for link, mass in masses.items():
        (inertial,) = root.findall(f"link[@name='{link}']/inertial")
        m = inertial.find("mass")
        scale = float(mass) / float(m.get("value"))
        m.set("value", repr(float(mass)))
        inertia = inertial.find("inertia")
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            inertia.set(key, repr(scale * float(inertia.get(key))))
    if payload is not None:
        parent, point, mass = payload
        link = etree.SubElement(root, "link", name="test_payload")
        inertial = etree.SubElement(link, "inertial")
        etree.SubElement(inertial, "origin", xyz=" ".join(map(repr, map(float, point))))
        etree.SubElement(inertial, "mass", value=repr(float(mass)))
        etree.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy="0", iyz="0", izz="0")
        joint = etree.SubElement(root, "joint", name="test_payload_fixed", type="fixed")
        etree.SubElement(joint, "parent", link=parent)
        etree.SubElement(joint, "child", link="test_payload")
    return etree.tostring(root)


@pytest.fixture(scope="session")
def with_masses(tmp_path_factory):
    """``with_masses(name, {link: kg}, payload=(link, point_m, kg))``: the
    built-in ``name`` loaded from a copy of its URDF in which each listed
    link has the given mass, its rotational inertia scaled by the same
    factor and its centre of mass unchanged, plus an optional point payload
    (a fixed child link that Pinocchio merges into the parent body).

    The dynamics of the result (``State`` H, C, G; Pinocchio's crba, Coriolis
    matrix, RNEA) are an independent reference for the regressors and the
    parameter sets: nothing of ``prr_dyn.identification`` or of the symbolic
    layer is involved. Only the Pinocchio path is used (no compiled library
    is built for it)."""
    directory = tmp_path_factory.mktemp("edited_urdf")
    count = [0]

    def make(name: str, masses: dict, payload=None):
        count[0] += 1
        path = directory / f"{count[0]}" / BUILTIN[name][0]
        path.parent.mkdir()
        path.write_bytes(_edited_urdf(name, masses, payload))
        mech = prr_dyn.load(path)
        mech.backend = "pinocchio"
        return mech
    return make


# ---------------------------------------------------------------------------
# closed-loop runs of the Lyapunov checks (test_synchronized, test_adaptive)
# ---------------------------------------------------------------------------

#: Fine step of the Lyapunov checks (s): 5 kHz, plain differences (no low-pass).
FINE_DT = 2e-4
#: Initial joint offset (m) of the Lyapunov runs: V(0) > 0.
OFFSET = np.array([0.4e-3, -0.3e-3, 0.25e-3])


def fine_setup(mech, name="ch4-line", duration=0.4):
    """Preset ``name``'s path at FINE_DT, cut at ``duration``, plant = the
    controllers' model (no damping, no payload)."""
    from prr_dyn.reference import trajectory
    from prr_dyn.simulation.simulator import PlantConfig
    from prr_dyn.thesis import experiments
    exp = experiments.get(name)
    task = trajectory.task_trajectory(exp.vertices, v_max=exp.v_max, a_max=exp.a_max,
                                      dt=FINE_DT, duration=max(duration, 0.25))
    ref = trajectory.to_joint_space(task, mech, experiments.prr_inverse_kinematics(mech))
    N = int(round(duration / FINE_DT)) + 1
    ref = trajectory.Reference(ref.t[:N], ref.q[:N], ref.dq[:N], ref.ddq[:N], ref.x[:N],
                               ref.dx[:N], ref.ddx[:N], ref.Jp[:N], ref.q_full[:N], None)
    plant = PlantConfig.default(mech, damping=0.0)
    return experiments.Setup(mech, exp, False, ref, plant, FINE_DT)


def run_from_offset(mech, st, controller, **options):
    """Simulate ``controller`` on ``st`` with exact sensors from q_d(0) + OFFSET
    (at rest); returns (result, controller, controller model)."""
    from prr_dyn.control import base, registry
    from prr_dyn.simulation.simulator import SensorConfig, Simulator
    sim = Simulator(mech, st.plant, SensorConfig.exact(), dt=st.dt)
    model = base.ControllerModel(mech, st.plant.armature, resources=sim.res)
    ctx = base.ControllerContext(mech, model, st.dt, st.plant.force_limit, st.experiment, st.reference)
    ctrl = registry.make(controller, ctx, **options)
    res = sim.run(ctrl, st.reference, q0=st.reference.q[0] + OFFSET, progress=False)
    return res, ctrl, model


def true_errors(mech, res, ref, gains, zeta=1.0):
    """e, ė, ε, e*, ū, r̄ (N × n) from the plant's true q, q̇ (thesis sign), and H, C."""
    from prr_dyn.control.base import ControllerModel
    from prr_dyn.simulation.simulator import drive_armature
    model = ControllerModel(mech, drive_armature(mech))

    def sync(de, Jp, Jp_d, dq_d):        # ε = ė + E of (3.5), written out here (not the law's)
        M = np.eye(len(de)) - Jp @ np.linalg.inv(Jp_d)
        return de + M @ dq_d / max(np.abs(M).sum(axis=1).max(), zeta)
    lam, gam = np.asarray(gains["lambda_per_s"]), np.asarray(gains["gamma_s"])
    N = len(res.t)
    out = {k: np.zeros((N, mech.n)) for k in ("e", "de", "eps", "estar", "u", "r")}
    H = np.zeros((N, mech.n, mech.n))
    C = np.zeros((N, mech.n, mech.n))
    for k in range(N):
        q, dq = res.q[k], res.dq[k]
        e, de = q - ref.q[k], dq - ref.dq[k]
        eps = sync(de, model.jacobian_p(q), ref.Jp[k], ref.dq[k])
        estar = e + gam * eps
        u = ref.dq[k] - lam * estar
        for key, v in (("e", e), ("de", de), ("eps", eps), ("estar", estar), ("u", u), ("r", dq - u)):
            out[key][k] = v
        H[k] = model.hcg(q, dq)[0]
        C[k] = model.hcg(q, dq)[1]
    out["H"], out["C"] = H, C
    return out


@pytest.fixture(scope="session")
def fine_loop():
    """The Lyapunov runs' tools: ``fine_setup``, ``run_from_offset``,
    ``true_errors``, ``FINE_DT``, ``OFFSET`` and ``PLAIN`` (controller options
    for plain differences, no low-pass)."""
    return SimpleNamespace(fine_setup=fine_setup, run_from_offset=run_from_offset,
                           true_errors=true_errors, FINE_DT=FINE_DT, OFFSET=OFFSET,
                           PLAIN=dict(velocity_cutoff_hz=np.inf, accel_cutoff_hz=np.inf))


_SYMBOLIC_CASES: dict = {}


@pytest.fixture(scope="session")
def symbolic_case():
    """``get(name, n_states)`` → (mech, reduced functions, states, qdd) of a
    built-in mechanism, built once per session (the symbolic build dominates:
    ~3-5 s for a spatial mechanism). The mechanism uses the Pinocchio back
    end: the reference, independent of CasADi."""
    import numpy as np

    from prr_dyn.model.properties import sample_states
    from prr_dyn.symbolic import reduced

    def get(name: str, n_states: int):
        if (name, n_states) not in _SYMBOLIC_CASES:
            mech = prr_dyn.load(name)
            mech.backend = "pinocchio"
            F = reduced.reduced_functions(mech)
            states, _ = sample_states(mech, n_states, seed=11)
            rng = np.random.default_rng(5)
            qdd = [rng.normal(size=mech.n) * (10.0 if mech.n_p else 1.0) for _ in states]
            _SYMBOLIC_CASES[name, n_states] = (mech, F, states, qdd)
        return _SYMBOLIC_CASES[name, n_states]
    return get

def hanging_equilibrium(mech):
    """The five-bar's stable equilibrium hanging below the motors (both
    proximal links pointing down), found from (−2.48, −3.80) rad, reached
    from neutral by continuation through (−2.5, −4.0) rad (a path that stays
    regular: homogenized inverse condition ≥ 0.018). Returns (q_a, full q)."""
    from prr_dyn.model import statics
    guess = statics.continue_to(mech, [[-2.5, -4.0], [-2.48, -3.80]])
    return statics.equilibrium(mech, [-2.48, -3.80], q_guess=guess)


@pytest.fixture(scope="session")
def five_bar_hanging(five_bar):
    """(q_a, full q) of the five-bar's hanging equilibrium."""
    return hanging_equilibrium(five_bar)


