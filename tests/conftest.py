"""Shared fixtures: the built-in mechanisms and two serial robots."""
from __future__ import annotations

from importlib import metadata
from pathlib import Path

import pinocchio as pin
import pytest

import prr_dyn


def example_robot_path(relative: str) -> Path:
    """A URDF of the example-robot-data wheel (data only, no Python module)."""
    root = Path(str(metadata.distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots")))
    return root / relative


SERIAL_ROBOTS = {"ur5": "ur_description/urdf/ur5_robot.urdf",
                 "panda": "panda_description/urdf/panda.urdf"}


@pytest.fixture(scope="session")
def prr():
    return prr_dyn.load("prr")


@pytest.fixture(scope="session")
def five_bar():
    return prr_dyn.load("five_bar")


@pytest.fixture(scope="session")
def five_bar_yaml():
    return prr_dyn.load("five_bar_yaml")


def load_serial(name: str):
    path = example_robot_path(SERIAL_ROBOTS[name])
    tree = pin.buildModelFromUrdf(str(path))
    joints = [tree.names[j] for j in range(1, tree.njoints)]
    return prr_dyn.load(path, actuated=joints)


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


@pytest.fixture(scope="session", params=["prr", "five_bar"])
def closed_chain(request):
    return prr_dyn.load(request.param)
