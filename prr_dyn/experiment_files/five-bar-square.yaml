# A square of the five-bar's tip in its vertical plane (gravity in the plane
# of motion), generic Newton IK; adaptive controllers estimate the masses of
# the proximal and distal links, starting 20 % low.
name: five-bar-square
title: five-bar tip square in the vertical plane
model: five_bar
units: {length: mm}
coordinates: [x, z]
vertices:
  - [0, 220]
  - [30, 220]
  - [30, 250]
  - [0, 250]
  - [0, 220]
limits: {v_max: 0.2, a_max: 2.0}
dwell: 0.3
parameters:
  m_proximal: {links: [proximal_1, proximal_2], initial: 0.16}
  m_distal: {links: [distal_1, distal_2], initial: 0.12}
