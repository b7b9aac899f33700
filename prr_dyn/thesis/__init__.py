"""The thesis's own P-R-R material: its analytic inverse kinematics (4.4) and
Jacobian (4.7) (``prr``), the experiment presets of chapters 4-6 with the
printed tables (``experiments``) and ``prr-dyn reproduce`` (``reproduce``).
Nothing in the model layer depends on this package."""
