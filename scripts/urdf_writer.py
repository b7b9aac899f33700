"""URDF text helpers shared by the mechanism generators (scripts/make_*_urdf.py).

Uniform-solid inertias (kg, m → kg·m² about the centre of mass, in the
body's principal axes) and the XML of links, joints, URDF+ ``<loop>``
cut joints, ``<transmission>`` drives and the prr-dyn ``<task>`` element.
Rotations are given as matrices and written as URDF roll-pitch-yaw
(R = Rz(yaw) Ry(pitch) Rx(roll)).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin


def f(x) -> str:
    """A float as the shortest decimal that reads back exactly."""
    return repr(float(x) + 0.0)      # + 0.0: no "-0.0"


def vec(v) -> str:
    return " ".join(f(x) for x in v)


def rpy(R) -> str:
    """URDF ``rpy`` of a rotation matrix."""
    return vec(pin.rpy.matrixToRpy(np.asarray(R, float)))


def rotation_from_x(x, hint=(0.0, 0.0, 1.0)) -> np.ndarray:
    """A right-handed frame whose x axis is ``x``: y = hint × x (normalized),
    z = x × y. ``hint`` must not be parallel to ``x``."""
    x = np.asarray(x, float) / np.linalg.norm(x)
    y = np.cross(hint, x)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def cylinder_x(m, radius, length):
    """(Ixx, Iyy, Izz) of a uniform solid cylinder along x."""
    return m * radius ** 2 / 2, m * (3 * radius ** 2 + length ** 2) / 12, m * (3 * radius ** 2 + length ** 2) / 12


def tube_x(m, r_out, r_in, length):
    """(Ixx, Iyy, Izz) of a uniform thick-walled tube along x."""
    r2 = r_out ** 2 + r_in ** 2
    return m * r2 / 2, m * (3 * r2 + length ** 2) / 12, m * (3 * r2 + length ** 2) / 12


def disk_z(m, radius, thickness):
    """(Ixx, Iyy, Izz) of a uniform disk with its axis along z."""
    side = m * (3 * radius ** 2 + thickness ** 2) / 12
    return side, side, m * radius ** 2 / 2


def box(m, a, b, c):
    """(Ixx, Iyy, Izz) of a uniform a × b × c box (edges along x, y, z)."""
    return m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12


def link(name, m=None, principal=None, com=(0.0, 0.0, 0.0), R=None) -> str:
    """A ``<link>``; with ``m`` an ``<inertial>`` of principal moments
    ``principal`` about the centre of mass ``com``, principal axes ``R``
    (None: the identity)."""
    R = np.eye(3) if R is None else R
    if m is None:
        return f'  <link name="{name}"/>\n'
    ixx, iyy, izz = principal
    return (f'  <link name="{name}">\n    <inertial>\n'
            f'      <origin xyz="{vec(com)}" rpy="{rpy(R)}"/>\n'
            f'      <mass value="{f(m)}"/>\n'
            f'      <inertia ixx="{f(ixx)}" ixy="0" ixz="0" iyy="{f(iyy)}" iyz="0" izz="{f(izz)}"/>\n'
            '    </inertial>\n  </link>\n')


def joint(name, kind, parent, child, xyz=(0.0, 0.0, 0.0), R=None, axis=(0, 0, 1),
          limit=None) -> str:
    """A ``<joint>``; ``limit`` = (lower, upper, effort, velocity) or None (fixed);
    ``R`` the rotation of the joint frame (None: the identity)."""
    R = np.eye(3) if R is None else R
    out = (f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n'
           f'    <child link="{child}"/>\n    <origin xyz="{vec(xyz)}" rpy="{rpy(R)}"/>\n')
    if kind != "fixed":
        out += f'    <axis xyz="{vec(axis)}"/>\n'
        lo, hi, effort, velocity = limit
        out += (f'    <limit lower="{f(lo)}" upper="{f(hi)}" effort="{f(effort)}" '
                f'velocity="{f(velocity)}"/>\n')
    return out + "  </joint>\n"


def ball_loop(name, pred, pred_xyz, succ, succ_xyz) -> str:
    """A spherical cut joint (point closure) between two link points."""
    return (f'  <loop name="{name}" type="spherical">\n'
            f'    <predecessor link="{pred}"><origin xyz="{vec(pred_xyz)}"/></predecessor>\n'
            f'    <successor link="{succ}"><origin xyz="{vec(succ_xyz)}"/></successor>\n'
            '  </loop>\n')


def transmission(joint_name, motor, reduction, motor_inertia, motor_damping) -> str:
    """A ros_control SimpleTransmission with prr-dyn's drive data."""
    return (f'  <transmission name="{joint_name}_transmission">\n'
            '    <type>transmission_interface/SimpleTransmission</type>\n'
            f'    <joint name="{joint_name}"><hardwareInterface>hardware_interface/EffortJointInterface'
            '</hardwareInterface></joint>\n'
            f'    <actuator name="{motor}"><mechanicalReduction>{f(reduction)}</mechanicalReduction>'
            f'<motorInertia>{f(motor_inertia)}</motorInertia><motorDamping>{f(motor_damping)}'
            '</motorDamping></actuator>\n  </transmission>\n')


def task(frame, coordinates) -> str:
    return f'  <task frame="{frame}" coordinates="{coordinates}"/>\n'


def generator_main(argv, doc: str, urdf_name: str, make, design, report, geometry) -> int:
    """The command line of a URDF generator script: ``--design`` runs the
    geometry search, ``--report`` measures ``urdf/<urdf_name>`` through
    prr_dyn, and by default the URDF of ``geometry`` goes to stdout."""
    import argparse
    import sys
    from pathlib import Path
    ap = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    ap.add_argument("--design", action="store_true", help="run the geometry search and print its result")
    ap.add_argument("--report", action="store_true", help=f"measure urdf/{urdf_name} through prr_dyn")
    args = ap.parse_args(argv)
    if args.design:
        design()
    elif args.report:
        report(Path(__file__).resolve().parent.parent / "urdf" / urdf_name)
    else:
        sys.stdout.write(make(geometry))
    return 0
