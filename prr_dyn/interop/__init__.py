"""Exchange formats: the mechanism written for other tools (MJCF for MuJoCo)."""
