"""What the robot measures: the one boundary between a simulator (or the real robot) and the
controller side (estimator). It lives in the lowest layer so that neither side imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class SensorReadings:
    """What a real robot measures, nothing more (noise already applied by the backend)."""

    time_s: float  # [s] simulation time
    imu_quaternion_xyzw: np.ndarray  # (4,) base orientation, world frame, xyzw
    imu_gyro_base: np.ndarray  # (3,) [rad/s] angular velocity in the base (IMU) frame
    imu_accelerometer_base: np.ndarray  # (3,) [m/s^2] specific force (a - g) in the base frame
    joint_position: np.ndarray  # (12,) [rad] encoders; wheel angles unwrapped
    joint_velocity: np.ndarray  # (12,) [rad/s]
    joint_torque: np.ndarray  # (12,) [N m] torque actually applied (after clamping)
