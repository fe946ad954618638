"""The robot state every layer above the estimator consumes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class RobotState:
    """Estimated (or, when explicitly asked for, ground-truth) state of the robot.

    ``q`` and ``v`` follow Pinocchio's conventions (``rollwalk.robot.model``): base
    quaternion xyzw, base twist in the **base** frame, wheels as (cos, sin) in ``q``.
    The world-frame fields are derived from ``q, v`` by the estimator, once per tick.
    """

    time_s: float  # [s]
    q: np.ndarray  # (nq,)
    v: np.ndarray  # (nv,)
    com_position_world: np.ndarray  # (3,) [m]
    com_velocity_world: np.ndarray  # (3,) [m/s]
    base_linear_velocity_world: np.ndarray  # (3,) [m/s]
    base_angular_velocity_world: np.ndarray  # (3,) [rad/s]
    wheel_centre_position_world: np.ndarray  # (2, 3) [m], rows (left, right)
    wheel_contact: np.ndarray  # (2,) bool, wheels believed to be on the ground (left, right)

    @property
    def base_position_world(self) -> np.ndarray:
        return self.q[0:3]

    @property
    def base_quaternion_xyzw(self) -> np.ndarray:
        return self.q[3:7]
