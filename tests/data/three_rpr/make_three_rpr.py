"""Write three_rpr.urdf: a planar 3-RPR in the horizontal plane (z up).

Base joints B_i on a circle of radius 0.5 m at 90°, 210°, 330°; platform
joints P_i on a circle of radius 0.15 m about the platform centre at 150°,
270°, 30° (the platform turned 60° against the base, so the leg lines do not
meet in one point: the home pose is not singular). Each leg: revolute
``base_rev_i`` at B_i, actuated prismatic ``leg_i`` along B_i → P_i (its
value is the extension from the home length), revolute ``platform_rev_i``
at P_i. Leg 1 carries the platform; legs 2 and 3 close on it by the loops
``platform_rev_2`` and ``platform_rev_3``. Every joint origin is computed
from the home pose, so all joints 0 is assembled.

Usage: python tests/data/three_rpr/make_three_rpr.py > tests/data/three_rpr/three_rpr.urdf
"""
import numpy as np

R_BASE, R_PLATFORM = 0.5, 0.15
B = [R_BASE * np.array([np.cos(a), np.sin(a)]) for a in np.radians([90, 210, 330])]
P = [R_PLATFORM * np.array([np.cos(a), np.sin(a)]) for a in np.radians([150, 270, 30])]
f = lambda x: repr(float(x))   # noqa: E731


def inertial(mass, ixx, iyy, izz, x=0.0, y=0.0):
    return (f'    <inertial>\n      <origin xyz="{f(x)} {f(y)} 0"/>\n      <mass value="{mass}"/>\n'
            f'      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/>\n'
            '    </inertial>\n')


out = ['<?xml version="1.0"?>',
       '<!-- A planar 3-RPR parallel manipulator (horizontal plane, z up); test data written',
       '     by make_three_rpr.py (same folder), which describes the geometry. -->',
       '<robot name="three_rpr">', '  <link name="base"/>']
for i in range(3):
    d = P[i] - B[i]
    length, alpha = np.linalg.norm(d), np.arctan2(d[1], d[0])
    n = i + 1
    out.append(f'''  <joint name="base_rev_{n}" type="revolute">
    <parent link="base"/>
    <child link="cylinder_{n}"/>
    <origin xyz="{f(B[i][0])} {f(B[i][1])} 0" rpy="0 0 {f(alpha)}"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="cylinder_{n}">
{inertial(1.0, 0.0005, 0.0105, 0.0105, 0.1)}  </link>
  <joint name="leg_{n}" type="prismatic">
    <parent link="cylinder_{n}"/>
    <child link="rod_{n}"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.1" effort="500" velocity="0.5"/>
  </joint>
  <link name="rod_{n}">
{inertial(0.5, 0.0001, 0.0083, 0.0083, length - 0.1)}  </link>''')
    if i == 0:
        out.append(f'''  <joint name="platform_rev_1" type="revolute">
    <parent link="rod_1"/>
    <child link="platform"/>
    <origin xyz="{f(length)} 0 0" rpy="0 0 {f(-alpha)}"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="platform">
{inertial(2.0, 0.004, 0.004, 0.0075, -P[0][0], -P[0][1])}  </link>
  <joint name="platform_center_joint" type="fixed">
    <parent link="platform"/>
    <child link="platform_center"/>
    <origin xyz="{f(-P[0][0])} {f(-P[0][1])} 0"/>
  </joint>
  <link name="platform_center"/>''')
for i in (1, 2):
    d = P[i] - B[i]
    rel = P[i] - P[0]
    out.append(f'''  <loop name="platform_rev_{i + 1}" type="revolute">
    <predecessor link="rod_{i + 1}"><origin xyz="{f(np.linalg.norm(d))} 0 0"/></predecessor>
    <successor link="platform"><origin xyz="{f(rel[0])} {f(rel[1])} 0"/></successor>
    <axis xyz="0 0 1"/>
  </loop>''')
for n in (1, 2, 3):
    out.append(f'''  <transmission name="leg_{n}_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="leg_{n}"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="motor_{n}"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>''')
out += ['  <task frame="platform_center" coordinates="x y rz"/>', '</robot>']
print("\n".join(out))
