"""The encoders of the actuated joints: quantization and noise of the
readings a controller gets (m | rad per count), and the thesis drive data
their default derives from.

In the model layer, below simulation and control: the simulator quantizes
with it, and a controller's gain rule reads its resolution
(:mod:`prr_dyn.control.gain_rule`). Also importable from
:mod:`prr_dyn.simulation.config`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["SensorConfig", "SCREW_LEAD", "ENCODER_COUNTS"]

#: Thesis Table 4.1: ball-screw lead (m), for the default encoder resolution.
#: (The drives' motor inertia and damping are in the URDF's transmissions.)
SCREW_LEAD = 6e-3

#: Encoder counts per motor revolution. The thesis names the motor (Aerotech
#: BM200 with built-in rotary encoder) but not the resolution; 4000 counts
#: (a 1000-line encoder read in quadrature) is that motor's standard option,
#: giving δ = lead / 4000 = 1.5 µm per count at the slider.
ENCODER_COUNTS = 4000


@dataclass(frozen=True)
class SensorConfig:
    """Encoders: quantization ``resolution`` (m | rad per count; 0 = none),
    additive Gaussian noise of standard deviation ``noise_std`` (same unit)
    before quantization, from ``numpy.random.default_rng(seed)``.

    Default: δ = lead / :data:`ENCODER_COUNTS` = 1.5 µm and noise of 0.5
    count (electrical noise and the screw's small backlash/compliance that a
    rigid-body plant does not model), seed 0.
    """
    resolution: float = SCREW_LEAD / ENCODER_COUNTS
    noise_std: float = 0.5 * SCREW_LEAD / ENCODER_COUNTS
    seed: int = 0

    @classmethod
    def exact(cls) -> SensorConfig:
        """No quantization, no noise (model-checking runs)."""
        return cls(0.0, 0.0, 0)

    def __post_init__(self):
        for k in ("resolution", "noise_std"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise InputValueError(f"sensor {k} must be >= 0, got {v!r}")
