"""What the two template models share: a linear inverted pendulum of constant CoM height."""

from __future__ import annotations

import math

from rollwalk.constants import GRAVITY


class InvertedPendulum:
    """Height ``com_height`` z_c [m] and gravity ``gravity`` g [m/s^2], both validated; ``omega``."""

    def __init__(self, com_height: float, gravity: float = GRAVITY) -> None:
        if not (math.isfinite(com_height) and com_height > 0.0):
            raise ValueError(f"com_height must be finite and > 0 [m], got {com_height!r}")
        if not (math.isfinite(gravity) and gravity > 0.0):
            raise ValueError(f"gravity must be finite and > 0 [m/s^2], got {gravity!r}")
        self.com_height = float(com_height)  # z_c [m]
        self.gravity = float(gravity)  # g [m/s^2]

    @property
    def omega(self) -> float:
        """Pendulum frequency ω = sqrt(g / z_c) [1/s]."""
        return math.sqrt(self.gravity / self.com_height)
