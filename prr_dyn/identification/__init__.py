"""Identification: physical parameter sets θ → inertial parameters π, base
parameters, least-squares identification, and the filtered regressor of the
composite adaptive law (thesis ch. 5)."""
