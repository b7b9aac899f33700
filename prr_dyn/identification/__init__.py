"""Identification: physical parameter sets θ → inertial parameters π and
drive-friction coefficients (docs/identification.md), base parameters,
least-squares identification, and the filtered regressor of the composite
adaptive law (thesis ch. 5)."""
