"""Shared fixtures-as-functions of the WBC tests: random states and state integration."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rollwalk.constants import GRAVITY
from rollwalk.robot.model import RobotModel
from rollwalk.wbc.tasks import MotionTask


def random_state(
    robot: RobotModel, rng: np.random.Generator, speed: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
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


def advance(
    robot: RobotModel, q: np.ndarray, v: np.ndarray, a: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """State after ``t`` [s] at constant acceleration ``a``: ``q ⊕ (v t + ½ a t²)``, ``v + a t``."""
    return pin.integrate(robot.pin_model, q, v * t + 0.5 * a * t * t), v + a * t


class BalanceReferences:
    """Stand references for the WBC from a sagittal Cart-LIPM LQR (test scaffolding; the real
    ones come from ``rollwalk.planning``).

    Cart-LIPM (eq. 3–4): ``ẍ_c = ω² (x_c − x_p)``, input ``u = ẍ_p`` (the wheels' acceleration),
    state ``[x_c − x*, ẋ_c, x_p − x*, ẋ_p]`` regulated to zero by LQR. The WBC gets the CoM's
    LIPM acceleration and the wheels' ``u`` as feed-forward (positions and velocities at their
    measured values); CoM y, z, the base orientation and the wheels' lateral position are fixed.
    """

    def __init__(
        self,
        com_position_world: np.ndarray,
        wheel_centre_position_world: np.ndarray,
        Q=(10.0, 1.0, 10.0, 1.0),
        R=1.0,
    ) -> None:
        import scipy.linalg

        from rollwalk.references import TaskReferences

        self.x_ref = float(np.mean(wheel_centre_position_world[:, 0]))  # CoM over the axles
        self.omega2 = GRAVITY / (com_position_world[2] - wheel_centre_position_world[0, 2] + 0.08)
        w2 = self.omega2
        A = np.array([[0, 1, 0, 0], [w2, 0, -w2, 0], [0, 0, 0, 1], [0, 0, 0, 0.0]])
        B = np.array([[0.0], [0.0], [0.0], [1.0]])
        P = scipy.linalg.solve_continuous_are(A, B, np.diag(Q), np.array([[R]]))
        self.K = (B.T @ P / R)[0]
        self.offset0 = wheel_centre_position_world[:, 0] - self.x_ref
        self.kp_side, self.kd_side = 25.0, 10.0  # [1/s²], [1/s]
        self.velocity_ref = 0.0  # [m/s], see advance()
        com_ref = np.array([self.x_ref, 0.0, com_position_world[2]])
        self.refs = TaskReferences(
            com_position_world=com_ref,
            base_rotation_world=np.eye(3),
            wheel_centre_position_world=np.array(wheel_centre_position_world, dtype=float),
        )

    def advance(self, dt: float, velocity_ref: float) -> None:
        """Roll: move the balance point at ``velocity_ref`` [m/s] (x) for ``dt`` [s]."""
        self.velocity_ref = velocity_ref
        self.x_ref += velocity_ref * dt

    def update(self, com_position_world, com_velocity_world, wheel_position_world, wheel_velocity_world):
        """The references for the current state; ``wheel_*`` (2, 3) rows (left, right)."""
        x_c, xd_c = com_position_world[0], com_velocity_world[0]
        x_p = float(np.mean(wheel_position_world[:, 0]))
        xd_p = float(np.mean(wheel_velocity_world[:, 0]))
        v_ref = self.velocity_ref
        u = -self.K @ np.array([x_c - self.x_ref, xd_c - v_ref, x_p - self.x_ref, xd_p - v_ref])
        refs = self.refs
        refs.com_position_world[0] = x_c
        refs.com_velocity_world[0] = xd_c
        refs.com_acceleration_world[0] = self.omega2 * (x_c - x_p)
        refs.wheel_centre_position_world[:, 0] = wheel_position_world[:, 0]
        refs.wheel_centre_velocity_world[:, 0] = wheel_velocity_world[:, 0]
        # keep the wheels side by side: PD on each wheel's offset from their mean (the
        # differential mode, i.e. the legs' relative yaw, is otherwise left to the posture task)
        offset = wheel_position_world[:, 0] - x_p - self.offset0
        offset_rate = wheel_velocity_world[:, 0] - xd_p
        refs.wheel_centre_acceleration_world[:, 0] = u - self.kp_side * offset - self.kd_side * offset_rate
        return refs


class BaseHeightTask(MotionTask):
    """A task from outside the built-in stack (no compiled kernel): the pelvis height toward
    ``height`` [m] with PD gains. The free-flyer's ``q[0:3]`` is the pelvis position (world),
    ``v[0:3]`` its linear velocity in the pelvis frame: ``ż = R[2] · v_lin``, and the drift is
    ``R[2] · (ω × v_lin)`` (ω = ``v[3:6]``, pelvis frame)."""

    name = "base_height"
    size = 1

    def __init__(self, height: float = 0.9, kp: float = 50.0, kd: float = 10.0) -> None:
        self.height, self.kp, self.kd = height, kp, kd

    def position(self, config) -> np.ndarray:
        return config.q[2:3].copy()

    def jacobian(self, config) -> np.ndarray:
        J = np.zeros((1, config.nv))
        J[0, 0:3] = config.base_rotation[2]
        return J

    def drift(self, config) -> np.ndarray:
        v = config.v
        return np.array([config.base_rotation[2] @ np.cross(v[3:6], v[0:3])])

    def desired_acceleration(self, config, refs) -> np.ndarray:
        rate = self.jacobian(config)[0] @ config.v
        return np.array([self.kp * (self.height - config.q[2]) - self.kd * rate])
