# A 6-DOF path of the Gough-Stewart platform (urdf/stewart.urdf): every
# segment translates and rotates at once, within the design workspace
# (|x|, |y|, |z - 0.6 m| <= 50 mm, each rotation-vector component <= 10 deg),
# under v_max 0.1 m/s, a_max 2 m/s^2 on the translational path (the rotation
# follows in proportion). Orientation: rotation vector relative to the
# neutral orientation (docs/experiments.md). Adaptive controllers estimate
# the platform, piston and housing masses, starting 20 % low.
name: stewart-6dof
title: Gough-Stewart 6-DOF path (translation and rotation)
model: stewart
units: {length: mm, angle: deg}
coordinates: [x, y, z, rx, ry, rz]
vertices:
  - [0, 0, 600, 0, 0, 0]
  - [30, -20, 630, 4, -3, 6]
  - [-25, 25, 580, -5, 4, -6]
  - [0, 0, 600, 0, 0, 0]
limits: {v_max: 0.1, a_max: 2.0}
dwell: 0.25
parameters:
  m_platform: {links: [platform], initial: 16.0}
  m_rod: {links: [rod_1, rod_2, rod_3, rod_4, rod_5, rod_6], initial: 1.2}
  m_cylinder: {links: [cylinder_1, cylinder_2, cylinder_3, cylinder_4, cylinder_5, cylinder_6], initial: 3.2}
# bandwidths (rad/s) chosen by `prr-dyn tune stewart-tuning --controllers pid ct sync as adaptive`
# (24-point grid, default plant and encoders; max joint error on the tuning path:
# pid 0.0594 mm, ct 0.0022 mm, sync 0.0023 mm, as 0.0117 mm, adaptive 0.0119 mm)
controllers:
  pid: {bandwidth: 136.7}
  ct: {bandwidth: 158.5}
  sync: {bandwidth: 158.5}
  as: {bandwidth: 213.1}
  adaptive: {bandwidth: 213.1}
