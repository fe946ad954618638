"""Physical constants and the names shared across layers (the lowest layer: imports nothing)."""

from __future__ import annotations

GRAVITY = 9.81  # g [m/s²], standard gravity as both simulators are configured
SIMULATORS = ("mujoco", "pybullet")  # the physics backends, in --sim order (default first)
SIDES = ("left", "right")  # wheel/leg order of every (2, …) array: row 0 left, row 1 right
