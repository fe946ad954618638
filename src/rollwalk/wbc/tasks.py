"""Whole-body control tasks of the whole robot (eq. 21–22), one :class:`~rollwalk.wbc.stack.StackTask`
class each (the per-wheel ones: :mod:`rollwalk.wbc.wheel_tasks`), and the built-in stack.

A motion task ``T`` has a Jacobian ``J_T`` (k, nv) and a drift ``J̇_T q̇`` (k,) (eq. 22); the
commanded task acceleration (eq. 21) is ``ẍ_c = K_P E(x*, x) + K_D (ẋ* − ẋ) + ẍ*``, and the
task is the equality ``[J_T 0] ξ = ẍ_c − J̇_T q̇`` (:meth:`MotionTask.rows`). ``position`` (or
``rotation``) is what the finite-difference harness (tests/wbc/test_tasks_fd.py) differentiates
to check ``J_T q̇``. The stack order (:data:`BUILTIN_TASKS`) is the rows' order in each level.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rollwalk.constants import GRAVITY
from rollwalk.references import TaskReferences
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.constraints import (
    FloatingBaseDynamics,
    FrictionPyramid,
    LineContact,
    NonholonomicConstraint,
    TorqueLimits,
    ZeroForce,
    ZeroMoment,
)
from rollwalk.wbc.joint_limits import JointPositionLimits
from rollwalk.wbc.stack import MotionTask, StackTask, force_slice
from rollwalk.wbc.wheel_tasks import (
    CoaxialWheelsTask,
    PointFootTask,
    StanceWheelTask,
    SwingWheelTask,
    SwingWheelTorqueTask,
    WheelCamberTask,
    WheelHeadingTask,
    WheelLock,
    WheelRimSpeedTask,
)

__all__ = [
    "BUILTIN_TASKS",
    "TASK_NAMES",
    "AccelerationRegularizationTask",
    "BaseOrientationTask",
    "BasePitchTask",
    "BaseRollTask",
    "BaseYawTask",
    "ComTask",
    "ForceRegularizationTask",
    "MotionTask",
    "PointFootTask",
    "PostureTask",
    "StanceWheelTask",
    "SwingWheelTask",
    "SwingWheelTorqueTask",
    "WheelCamberTask",
    "WheelHeadingTask",
    "WheelLock",
    "WheelRimSpeedTask",
    "YawMomentumTask",
]


def _triple(x) -> np.ndarray:  # noqa: ANN001
    return np.broadcast_to(np.asarray(x, float), (3,)).copy()


class ComTask(MotionTask):
    """CoM tracking (eq. 21–22 with J_T = J_com): gains ``kp`` [1/s²], ``kd`` [1/s] per axis."""

    name = "com"
    size = 3

    def __init__(self, kp: np.ndarray | float, kd: np.ndarray | float) -> None:
        self.kp, self.kd = _triple(kp), _triple(kd)

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(config.com_kp, config.com_kd)]

    def position(self, config: Configuration) -> np.ndarray:
        return config.com_position

    def jacobian(self, config: Configuration) -> np.ndarray:
        return config.com_jacobian

    def drift(self, config: Configuration) -> np.ndarray:
        return config.com_drift

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return (
            self.kp * (refs.com_position_world - config.com_position)
            + self.kd * (refs.com_velocity_world - config.com_velocity)
            + refs.com_acceleration_world
        )


class BaseOrientationTask(MotionTask):
    """Base orientation toward ``refs.base_rotation_world``: ``E = log₃(R* Rᵀ)`` (world frame)
    [rad], angular velocity toward ``refs.base_angular_velocity_world``."""

    name = "base_orientation"
    size = 3
    rotation_axes = slice(0, 3)

    def __init__(self, kp: np.ndarray | float, kd: np.ndarray | float) -> None:
        self.kp, self.kd = _triple(kp), _triple(kd)

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(config.base_kp, config.base_kd)]

    def rotation(self, config: Configuration) -> np.ndarray:
        return config.base_rotation

    def jacobian(self, config: Configuration) -> np.ndarray:
        return config.base_angular_jacobian

    def drift(self, config: Configuration) -> np.ndarray:
        return config.base_angular_drift

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        error = pin.log3(refs.base_rotation_world @ config.base_rotation.T)
        return self.kp * error + self.kd * (refs.base_angular_velocity_world - config.base_angular_velocity)


class _BaseAxisTask(BaseOrientationTask):
    """One world-axis row of :class:`BaseOrientationTask` (``axis`` 0 roll, 1 pitch, 2 yaw), so
    that single support can weight the base's axes apart (WBCConfig)."""

    size = 1
    axis = 2

    def __init_subclass__(cls, **kwargs) -> None:  # noqa: ANN003
        super().__init_subclass__(**kwargs)
        cls.rotation_axes = slice(cls.axis, cls.axis + 1)  # of the world angular velocity

    def jacobian(self, config: Configuration) -> np.ndarray:  # (1, nv)
        return config.base_angular_jacobian[self.rotation_axes]

    def drift(self, config: Configuration) -> np.ndarray:
        return config.base_angular_drift[self.rotation_axes]

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return super().desired_acceleration(config, refs)[self.rotation_axes]


class BaseRollTask(_BaseAxisTask):
    """The world-x row of :class:`BaseOrientationTask` (roll)."""

    name = "base_roll"
    axis = 0


class BasePitchTask(_BaseAxisTask):
    """The world-y row of :class:`BaseOrientationTask` (pitch)."""

    name = "base_pitch"
    axis = 1


class BaseYawTask(_BaseAxisTask):
    """The world-z row of :class:`BaseOrientationTask` (heading, toward the yaw of
    ``refs.base_rotation_world``): a rolling stance wheel turns with the base, and at speed a
    small yaw error becomes a large lateral velocity, so the heading can be kept at a higher
    priority than roll and pitch in single support."""

    name = "base_yaw"
    axis = 2


class YawMomentumTask(MotionTask):
    """Damps the centroidal angular momentum about the world vertical, ``k̇_z = −d k_z``, with
    ``k_z = A_G,z(q) q̇`` (Pinocchio's centroidal map; ``computeCentroidalMapTimeVariation``
    gives ``Ȧ_G`` for the drift): the row ``A_G,z q̈ / m = −(d k_z + Ȧ_G,z q̇) / m`` [m²/s²]
    (divided by the total mass ``m``, the size of the other tasks' accelerations).

    Why yaw: on one point-like contact the CoM task fixes the roll and pitch rates of ``k_G``
    (the LIPM force points through the CoM, the ALIP planner accounts for the rest), but
    nothing in the LIPM holds ``k_z``; only the tyre's pivot moment (``torsion_coefficient``)
    can change it. A swing leg travelling forward beside the stance wheel carries yaw
    momentum, and without this task the QP let the base and the stance leg's hip yaw take it
    up: the heading swung ±0.3–0.6 rad a step while walking forward (docs/architecture.md).
    Damping alone leaves the heading where the swings put it (walking backward it settled
    0.36 rad off, MuJoCo); so the momentum is damped toward the one that turns the robot back,
    ``k_z* = I_z k_ψ e_ψ``, with ``e_ψ`` the base's yaw error to ``refs.base_rotation_world``
    and ``I_z`` the composite yaw inertia at the nominal posture (Pinocchio's ``ccrba``):
    ``k̇_z = −d (k_z − k_z*)``. ``d`` and ``k_ψ`` are ``WBCConfig.yaw_momentum_damping`` and
    ``yaw_momentum_heading_gain``. In no stack by default (walking puts it in single support)."""

    name = "yaw_momentum"
    size = 1

    def __init__(self, robot, damping: float, heading_gain: float = 0.0) -> None:  # noqa: ANN001
        self.model = robot.pin_model
        self.data = self.model.createData()  # its own: Ȧ_G is not among Configuration's terms
        self.inverse_mass = 1.0 / robot.total_mass  # [1/kg]
        self.damping = float(damping)  # d [1/s]
        self.heading_gain = float(heading_gain)  # k_ψ [1/s]
        q = robot.nominal_configuration()
        pin.ccrba(self.model, self.data, q, np.zeros(self.model.nv))
        self.yaw_inertia = float(self.data.Ig.inertia[2, 2])  # I_z [kg m²]

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(robot, config.yaw_momentum_damping, config.yaw_momentum_heading_gain)]

    def _target(self, config: Configuration, refs: TaskReferences) -> float:
        """``k_z* / m`` [m²/s]: the yaw momentum that turns the base back to its heading."""
        if self.heading_gain == 0.0:
            return 0.0
        error = pin.log3(refs.base_rotation_world @ config.base_rotation.T)[2]  # [rad]
        return self.yaw_inertia * self.heading_gain * float(error) * self.inverse_mass

    def _terms(self, config: Configuration) -> tuple[np.ndarray, float, float]:
        """(``A_G,z / m`` (1, nv) [m], ``Ȧ_G,z q̇ / m`` [m²/s²], ``k_z / m`` [m²/s])."""
        dAg = pin.computeCentroidalMapTimeVariation(self.model, self.data, config.q, config.v)
        row = self.data.Ag[5:6] * self.inverse_mass
        return row, float(dAg[5] @ config.v) * self.inverse_mass, float(row[0] @ config.v)

    def jacobian(self, config: Configuration) -> np.ndarray:
        return self._terms(config)[0]

    def drift(self, config: Configuration) -> np.ndarray:
        return np.array([self._terms(config)[1]])

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return np.array([-self.damping * (self._terms(config)[2] - self._target(config, refs))])

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        row, drift, momentum = self._terms(config)  # one Pinocchio call a tick
        A[:, : config.nv] = row
        b[0] = -self.damping * (momentum - self._target(config, refs)) - drift


class PostureTask(MotionTask):
    """Joint posture regularisation toward ``refs.posture_joint_positions`` (or the nominal
    posture) on the joints in ``joint_indices`` (joint-vector positions; the controller's stack
    leaves the wheels out, their angle is free)."""

    name = "posture"
    constant_matrix = True

    def __init__(self, robot, joint_indices: np.ndarray, kp: float, kd: float) -> None:  # noqa: ANN001
        self.joint_indices = np.asarray(joint_indices)
        self.idx_v = robot.actuated_idx_v[self.joint_indices]
        self.idx_q = np.array([robot.joints[k].idx_q for k in self.joint_indices])
        assert all(robot.joints[k].nq == 1 for k in self.joint_indices), "posture on revolute joints only"
        self.nominal = robot.nominal_joint_positions()
        self.kp = float(kp)
        self.kd = float(kd)
        self.size = len(self.idx_v)
        self._J = np.zeros((self.size, robot.nv))
        self._J[np.arange(self.size), self.idx_v] = 1.0
        self._zeros = np.zeros(self.size)

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        wheels = robot.wheel_joint_indices
        joints = np.array([k for k in range(robot.num_actuated) if k not in wheels])
        return [cls(robot, joints, config.posture_kp, config.posture_kd)]

    def position(self, config: Configuration) -> np.ndarray:
        return config.q[self.idx_q]

    def jacobian(self, config: Configuration) -> np.ndarray:
        return self._J

    def drift(self, config: Configuration) -> np.ndarray:
        return self._zeros

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        target = self.nominal if refs.posture_joint_positions is None else refs.posture_joint_positions
        return self.kp * (target[self.joint_indices] - config.q[self.idx_q]) - self.kd * config.v[self.idx_v]

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        if A is not None:
            A[:, : config.nv] = self._J
        b[:] = self.desired_acceleration(config, refs)  # no drift


class ForceRegularizationTask(StackTask):
    """Contact forces toward an even share of the weight on the stance wheels, contact moments
    toward zero (small weight). One row per force and moment entry of ξ (the moment rows are
    zero in point-contact patterns, which have no moment columns)."""

    name = "force_regularization"
    constant = True

    def __init__(self, total_weight_n: float, num_wheels: int) -> None:
        self.total_weight_n = total_weight_n  # [N] m g
        self.size = 5 * num_wheels

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(robot.total_mass * GRAVITY, robot.num_wheels)]

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        nv = config.nv
        A[:, nv:] = np.eye(self.size)[:, : A.shape[1] - nv]
        b.fill(0.0)
        contact = refs.wheel_contact
        n_contact = max(sum(contact), 1)
        for i in range(config.num_wheels):
            if contact[i]:
                b[force_slice(0, i).start + 2] = self.total_weight_n / n_contact


class AccelerationRegularizationTask(StackTask):
    """``q̈ = −k_d q̇`` on all joints (small weight): makes the last level strictly convex and
    damps motions no other task constrains."""

    name = "acceleration_regularization"
    constant_matrix = True

    def __init__(self, nv: int, kd: float = 0.0) -> None:
        self.kd = kd
        self.size = nv
        self.constant = kd == 0.0

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(robot.nv, config.acceleration_damping)]

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        if A is not None:
            A[:, : config.nv] = np.eye(config.nv)
        if self.kd == 0.0:
            b.fill(0.0)
        else:
            np.multiply(config.v, -self.kd, out=b)


# The built-in stack, in the rows' order inside each level; PER_WHEEL_BLOCK's classes are
# interleaved wheel by wheel (rolling, friction, … of wheel 0, then of wheel 1).
PER_WHEEL_BLOCK = (
    NonholonomicConstraint,
    FrictionPyramid,
    StanceWheelTask,
    PointFootTask,
    LineContact,
    ZeroForce,
    ZeroMoment,
    SwingWheelTask,
    SwingWheelTorqueTask,
    WheelRimSpeedTask,
    WheelLock,
)
BUILTIN_TASKS = (
    FloatingBaseDynamics,
    TorqueLimits,
    JointPositionLimits,
    *PER_WHEEL_BLOCK,
    ComTask,
    BaseOrientationTask,
    WheelHeadingTask,
    CoaxialWheelsTask,
    WheelCamberTask,
    BaseRollTask,
    BasePitchTask,
    BaseYawTask,
    YawMomentumTask,
    PostureTask,
    ForceRegularizationTask,
    AccelerationRegularizationTask,
)
TASK_NAMES = tuple(cls.name for cls in BUILTIN_TASKS if not cls.hard)  # the config keys
