# A triangle of the 3-RPR's platform centre (tests/data/three_rpr, horizontal
# plane: no gravity on the motion), translating and turning at once; no
# `controllers:` entry, so every controller runs with the gains of its rule.
name: three-rpr-triangle
title: 3-RPR platform triangle (translation and rotation)
model: three_rpr.urdf
units: {length: mm, angle: deg}
coordinates: [x, y, rz]
vertices:
  - [0, 0, 0]
  - [20, 0, 3]
  - [0, 20, -3]
  - [0, 0, 0]
limits: {v_max: 0.2, a_max: 2.0}
dwell: 0.3
