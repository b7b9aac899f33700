# The tuning path of the Gough-Stewart platform for the one tuning protocol
# (prr-dyn tune stewart-tuning): a different 6-DOF triangle from that of
# stewart-6dof, with the same limits, within the design workspace.
name: stewart-tuning
title: Gough-Stewart tuning triangle (not the reported path)
model: stewart
units: {length: mm, angle: deg}
coordinates: [x, y, z, rx, ry, rz]
vertices:
  - [0, 0, 600, 0, 0, 0]
  - [-20, -30, 620, -3, 5, 4]
  - [25, 15, 585, 5, -4, -5]
  - [0, 0, 600, 0, 0, 0]
limits: {v_max: 0.1, a_max: 2.0}
dwell: 0.25
parameters:
  m_platform: {links: [platform], initial: 16.0}
  m_rod: {links: [rod_1, rod_2, rod_3, rod_4, rod_5, rod_6], initial: 1.2}
  m_cylinder: {links: [cylinder_1, cylinder_2, cylinder_3, cylinder_4, cylinder_5, cylinder_6], initial: 3.2}
