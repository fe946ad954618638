"""Under-actuated LIPM: the frontal-plane (or, for walking, also sagittal) template, eq. (2), (7)-(8).

State ``y = [y_c, ẏ_c]`` (CoM position [m], velocity [m/s]); the ZMP ``y_p`` [m] is the stance
foot (wheel contact), constant during a step::

    ÿ_c = ω² (y_c − y_p)                                   (eq. 2)
    y(t) = A_y(t) y_0 + B_y(t) y_p                         (eq. 7, 8)
"""

from __future__ import annotations

import math

import numpy as np

from rollwalk.models.pendulum import InvertedPendulum


class LIPM(InvertedPendulum):
    """Point-foot LIPM with constant CoM height ``com_height`` [m]."""

    def transition(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(A_y(t) (2, 2), B_y(t) (2,))`` of eq. (8) for a step of duration ``t`` [s]."""
        w = self.omega
        c = math.cosh(w * t)
        s = math.sinh(w * t)
        A = np.array([[c, s / w], [w * s, c]])
        B = np.array([1.0 - c, -w * s])
        return A, B

    def propagate(self, y_c: float, yd_c: float, y_p: float, t: float) -> tuple[float, float, float]:
        """CoM ``(y_c [m], ẏ_c [m/s], ÿ_c [m/s^2])`` after ``t`` [s] on foot ``y_p`` (eq. 7)."""
        w = self.omega
        c = math.cosh(w * t)
        s = math.sinh(w * t)
        e = y_c - y_p
        pos = y_p + e * c + yd_c / w * s
        vel = e * w * s + yd_c * c
        return pos, vel, w * w * (pos - y_p)

    def orbital_energy(self, y_c: float, yd_c: float, y_p: float) -> float:
        """Orbital energy ``ẏ²/2 − ω²(y_c − y_p)²/2`` [m²/s²] (conserved during a step)."""
        return 0.5 * yd_c**2 - 0.5 * self.omega**2 * (y_c - y_p) ** 2
