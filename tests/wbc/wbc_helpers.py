"""Shared fixtures-as-functions of the WBC tests: random states and state integration."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rollwalk.robot.model import RobotModel


def random_state(robot: RobotModel, rng: np.random.Generator, speed: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A random configuration (joints within limits, any base orientation) and velocity."""
    joints = robot.nominal_joint_positions() + rng.uniform(-0.3, 0.3, robot.num_actuated)
    for k, j in enumerate(robot.joints):
        if j.nq == 1:
            joints[k] = np.clip(joints[k], robot.position_lower[k], robot.position_upper[k])
        else:
            joints[k] = rng.uniform(-np.pi, np.pi)
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(*rng.uniform(-0.4, 0.4, 3))).coeffs()
    q = robot.configuration(rng.uniform(-1, 1, 3), quat, joints)
    v = speed * rng.normal(size=robot.nv)
    return q, v


def advance(robot: RobotModel, q: np.ndarray, v: np.ndarray, a: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """State after ``t`` [s] at constant acceleration ``a``: ``q ⊕ (v t + ½ a t²)``, ``v + a t``."""
    return pin.integrate(robot.pin_model, q, v * t + 0.5 * a * t * t), v + a * t
