"""Whole-body control tasks (eq. 21–22), one :class:`~rollwalk.wbc.stack.StackTask` class each.

A motion task ``T`` has a Jacobian ``J_T`` (k, nv) and a drift ``J̇_T q̇`` (k,) (eq. 22); the
commanded task acceleration (eq. 21) is ``ẍ_c = K_P E(x*, x) + K_D (ẋ* − ẋ) + ẍ*``, and the
task is the equality ``[J_T 0] ξ = ẍ_c − J̇_T q̇`` (:meth:`MotionTask.rows`). ``position`` (or
``rotation``) is what the finite-difference harness (tests/wbc/test_tasks_fd.py) differentiates
to check ``J_T q̇``. The stack order (:data:`BUILTIN_TASKS`) is the rows' order in each level.
"""

from __future__ import annotations

import math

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
from rollwalk.wbc.stack import ContactPattern, StackTask, force_slice, side_name


def _triple(x) -> np.ndarray:  # noqa: ANN001
    return np.broadcast_to(np.asarray(x, float), (3,)).copy()


class MotionTask(StackTask):
    """Acceleration-level task: subclasses define ``jacobian``, ``drift`` and
    ``desired_acceleration``; :meth:`rows` writes ``[J 0] ξ = ẍ_c − J̇ q̇``."""

    def jacobian(self, config: Configuration) -> np.ndarray:  # (k, nv)
        raise NotImplementedError

    def drift(self, config: Configuration) -> np.ndarray:  # (k,) J̇ q̇
        raise NotImplementedError

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        raise NotImplementedError

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        if A is not None:
            A[:, : config.nv] = self.jacobian(config)
        np.subtract(self.desired_acceleration(config, refs), self.drift(config), out=b)


class _PerWheel:
    """``build``: one instance per wheel, ``cls(wheel, *args(config))``."""

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        return [cls(i, *cls.arguments(robot, config)) for i in range(robot.num_wheels)]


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


class BaseYawTask(BaseOrientationTask):
    """The world-z row of :class:`BaseOrientationTask` (heading, toward the yaw of
    ``refs.base_rotation_world``): a rolling stance wheel turns with the base, and at speed a
    small yaw error becomes a large lateral velocity, so the heading can be kept at a higher
    priority than roll and pitch in single support."""

    name = "base_yaw"
    size = 1
    rotation_axes = slice(2, 3)  # of the world angular velocity (the harness's d/dt of rotation)

    def jacobian(self, config: Configuration) -> np.ndarray:  # (1, nv)
        return config.base_angular_jacobian[2:3]

    def drift(self, config: Configuration) -> np.ndarray:
        return config.base_angular_drift[2:3]

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return super().desired_acceleration(config, refs)[2:3]


class WheelCentreTask(_PerWheel, MotionTask):
    """Wheel-centre W position tracking on the first ``num_axes`` world axes: 3 (x, y, z) for a
    swing wheel (:class:`SwingWheelTask`), 2 (x, y) for a stance wheel (:class:`StanceWheelTask`),
    whose height the ground fixes."""

    def __init__(self, wheel: int, kp: float, kd: float, num_axes: int = 3) -> None:
        self.wheel = wheel
        self.size = num_axes
        self.axes = slice(0, num_axes)  # (x, y, z) or (x, y)
        self.kp = float(kp)
        self.kd = float(kd)

    @property
    def label(self) -> str:
        return f"wheel_centre_{side_name(self.wheel)}"

    def position(self, config: Configuration) -> np.ndarray:
        return config.wheel_position[self.wheel, self.axes]

    def jacobian(self, config: Configuration) -> np.ndarray:
        return config.wheel_jacobian[self.wheel, self.axes]

    def drift(self, config: Configuration) -> np.ndarray:
        return config.wheel_drift[self.wheel, self.axes]

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        i, ax = self.wheel, self.axes
        return (
            self.kp * (refs.wheel_centre_position_world[i, ax] - config.wheel_position[i, ax])
            + self.kd * (refs.wheel_centre_velocity_world[i, ax] - config.wheel_velocity[i, ax])
            + refs.wheel_centre_acceleration_world[i, ax]
        )


class StanceWheelTask(WheelCentreTask):
    """A stance wheel's centre, horizontally (``stance_wheel_axes`` world axes), soft: shares
    level 1 with the CoM as in the paper (Section IV; the planner's Cart-LIPM gives it)."""

    name = "stance_wheel"

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.stance_wheel_kp, config.stance_wheel_kd, config.stance_wheel_axes

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.contact[self.wheel]


class SwingWheelTask(WheelCentreTask):
    """A swing wheel's centre along the swing trajectory (x, y, z)."""

    name = "swing_wheel"

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.swing_wheel_kp, config.swing_wheel_kd

    def active(self, pattern: ContactPattern) -> bool:
        return not pattern.contact[self.wheel]


class _ZeroWheelRefs:
    """Wheel-centre references that are all zero (the point-foot rows only damp velocity)."""

    def __init__(self, num_wheels: int) -> None:
        zeros = np.zeros((num_wheels, 3))
        self.wheel_centre_position_world = self.wheel_centre_velocity_world = zeros
        self.wheel_centre_acceleration_world = zeros


class PointFootTask(WheelCentreTask):
    """Walking: a locked wheel still rolls on the ground when the shank pitches; holding the
    stance wheel centre's forward velocity at 0 (``ẍ_W = −k ẋ_W``, no slip) makes the contact
    a point. A level-0 constraint when ``point_foot`` is not in the level map."""

    name = "point_foot"
    hard_when_unlisted = True

    def __init__(self, wheel: int, kd: float, num_wheels: int) -> None:
        super().__init__(wheel, 0.0, kd, num_axes=1)
        self._zero_refs = _ZeroWheelRefs(num_wheels)

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.point_foot_gain, robot.num_wheels

    @property
    def label(self) -> str:
        return f"point_foot_{side_name(self.wheel)}"

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.contact[self.wheel] and pattern.wheels_locked

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return super().desired_acceleration(config, self._zero_refs)


class _AxleComponentTask(_PerWheel, MotionTask):
    """A component of the wheel axle ``ŷ_W`` toward 0, with ``ŷ̇ = ω × ŷ`` (the spin about ŷ
    drops out): Jacobian rows from the wheel's angular Jacobian, drift
    ``(α_drift × ŷ + ω × (ω × ŷ))`` (plain floats: three np.cross calls cost ~40 µs)."""

    size = 1

    def __init__(self, wheel: int, kp: float, kd: float) -> None:
        self.wheel = wheel
        self.kp = float(kp)
        self.kd = float(kd)

    def terms(self, config: Configuration, refs: TaskReferences | None = None):  # noqa: ANN201
        """(Jacobian row (nv,), drift, the component's value) for ``refs`` (None: the
        default references)."""
        raise NotImplementedError

    def position(self, config: Configuration) -> np.ndarray:
        return np.array([self.terms(config)[2]])

    def jacobian(self, config: Configuration) -> np.ndarray:
        return self.terms(config)[0][None, :]

    def drift(self, config: Configuration) -> np.ndarray:
        return np.array([self.terms(config)[1]])

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        row, drift, value = self.terms(config, refs)
        A[0, : config.nv] = row
        rate = float(row @ config.v)  # BLAS ddot, as the kernel's np.dot
        b[0] = (self.kp * (0.0 - value) - self.kd * rate) - drift

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        row, _, value = self.terms(config, refs)
        return np.array([self.kp * (0.0 - value) - self.kd * float(row @ config.v)])


class WheelHeadingTask(_AxleComponentTask):
    """Wheel heading toward ``ψ* = refs.wheel_heading_world[wheel]`` [rad] (yaw of the wheel's
    rolling direction in the world): the axle's component along that direction,
    ``f̂ · ŷ_W`` with ``f̂ = (cos ψ*, sin ψ*, 0)``, toward 0. At ψ* = 0 (the paper's no-steering
    assumption, Section III-A) it is ``ŷ_x``: ``d(ŷ_x)/dt = ŷ_z ω_y − ŷ_y ω_z``, Jacobian
    ``ŷ_z J_ω,y − ŷ_y J_ω,z`` (1, nv), drift ``(α_drift × ŷ + ω × (ω × ŷ))_x``; otherwise
    ``cos ψ*`` times that plus ``sin ψ*`` times the y-component's terms (computed only when
    ψ* ≠ 0, which keeps the ψ* = 0 floats, signed zeros included, those of ŷ_x alone).

    A rolling wheel goes where it heads: at 4.5 m/s a 0.05 rad heading error is 0.22 m/s
    sideways.
    """

    name = "wheel_heading"

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.base_kp[2], config.base_kd[2]

    def terms(self, config: Configuration, refs: TaskReferences | None = None):  # noqa: ANN201
        i = self.wheel
        J = config.wheel_jacobian[i]
        y0, y1, y2 = config.wheel_axis[i].tolist()
        w0, w1, w2 = config.wheel_angular_velocity[i].tolist()
        _, _, _, a0, a1, a2 = config.wheel_drift[i].tolist()
        c0, c1, c2 = w1 * y2 - w2 * y1, w2 * y0 - w0 * y2, w0 * y1 - w1 * y0  # ω × ŷ
        row = J[4] * y2 - y1 * J[5]
        drift = (a1 * y2 - a2 * y1) + (w1 * c2 - w2 * c1)
        heading = 0.0 if refs is None else float(refs.wheel_heading_world[i])
        if heading == 0.0:
            return row, drift, y0
        c, s = math.cos(heading), math.sin(heading)
        row_y = J[5] * y0 - y2 * J[3]
        drift_y = (a2 * y0 - a0 * y2) + (w2 * c0 - w0 * c2)
        return c * row + s * row_y, c * drift + s * drift_y, c * y0 + s * y1


class WheelCamberTask(_AxleComponentTask):
    """Wheel camber: the world-z component of the wheel axle ``ŷ_W`` toward 0 (the wheel plane
    vertical). ``d(ŷ_z)/dt = ω_x ŷ_y − ω_y ŷ_x``: Jacobian ``ŷ_y J_ω,x − ŷ_x J_ω,y`` (1, nv),
    drift ``(α_drift × ŷ + ω × (ω × ŷ))_z``. On swing wheels only unless
    ``camber_stance_wheels``.

    Nothing else fixes the camber in single support (the ankle roll is the leg's fifth joint
    for four wheel-centre and heading rows): the swing wheels tilted 0.3–0.47 (axle z) in the
    air and landed on their rims, and the ±0.26 rad ankle rolls ran into their limits.
    """

    name = "wheel_camber"

    def __init__(self, wheel: int, kp: float, kd: float, stance_too: bool = False) -> None:
        super().__init__(wheel, kp, kd)
        self.stance_too = stance_too

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return config.base_kp[0], config.base_kd[0], config.camber_stance_wheels

    def active(self, pattern: ContactPattern) -> bool:
        return self.stance_too or not pattern.contact[self.wheel]

    def terms(self, config: Configuration, refs: TaskReferences | None = None):  # noqa: ANN201
        i = self.wheel
        J = config.wheel_jacobian[i]
        y0, y1, y2 = config.wheel_axis[i].tolist()
        w0, w1, w2 = config.wheel_angular_velocity[i].tolist()
        _, _, _, a0, a1, a2 = config.wheel_drift[i].tolist()
        c0, c1 = w1 * y2 - w2 * y1, w2 * y0 - w0 * y2  # (ω × ŷ)_x, (ω × ŷ)_y
        return J[3] * y1 - y0 * J[4], (a0 * y1 - a1 * y0) + (w0 * c1 - w1 * c0), y2


class WheelRimSpeedTask(_PerWheel, MotionTask):
    """Swing wheel spin matched to its travel: the forward velocity of the wheel-body point at
    the bottom of the rim (``C``, eq. 16) toward 0, ``ẍ_C = −k ẋ_C``. A wheel that lands with
    that velocity rolls on at once instead of skidding (at 4.5 m/s an unspun wheel slips
    ≈ 1 m/s in PyBullet on landing). The leg's motion enters through ``J_C`` too, but only the
    wheel joint is free once the centre is tracked, so it is what this task sets. Hybrid
    swing only (the wheels are not locked)."""

    name = "swing_wheel_spin"
    size = 1

    def __init__(self, wheel: int, kd: float) -> None:
        self.wheel = wheel
        self.kd = float(kd)

    @classmethod
    def arguments(cls, robot, config) -> tuple:  # noqa: ANN001
        return (config.swing_wheel_spin_gain,)

    def active(self, pattern: ContactPattern) -> bool:
        return not pattern.contact[self.wheel] and not pattern.wheels_locked

    def jacobian(self, config: Configuration) -> np.ndarray:  # (1, nv)
        return config.contact_jacobian[self.wheel, 0:1]

    def drift(self, config: Configuration) -> np.ndarray:
        return config.contact_drift[self.wheel, 0:1]

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return -self.kd * (config.contact_jacobian[self.wheel, 0:1] @ config.v)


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


class SwingWheelTorqueTask(_PerWheel, StackTask):
    """Minimum torque of a swing wheel's joint (the paper's choice for its spin; hybrid swing
    only), through eq. (15b): ``τ = M_τ q̈ + h_τ − J_C,τᵀ λ − J_μ,τᵀ μ``, i.e.
    ``[M_τ, −J_C,τᵀ, −J_μ,τᵀ] ξ = −h_τ``."""

    name = "swing_wheel_torque"
    size = 1

    def __init__(self, wheel: int, wheel_idx_v: int) -> None:
        self.wheel = wheel
        self.idx_v = np.array([int(wheel_idx_v)])

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        idx = robot.wheel_joint_indices
        return [cls(i, robot.actuated_idx_v[idx[i]]) for i in range(robot.num_wheels)]

    def active(self, pattern: ContactPattern) -> bool:
        return not pattern.contact[self.wheel] and not pattern.wheels_locked

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        nv, idx = config.nv, self.idx_v
        forces = 3 * config.num_wheels
        A[:, :nv] = config.M[idx]
        np.negative(config.contact_jacobian[:, :, idx].reshape(forces, -1).T, out=A[:, nv : nv + forces])
        if A.shape[1] > nv + forces:  # the moment block (line-contact patterns only)
            np.negative(
                config.moment_jacobian[:, :, idx].reshape(A.shape[1] - nv - forces, -1).T,
                out=A[:, nv + forces :],
            )
        np.negative(config.h[idx], out=b)


class WheelLock(_PerWheel, StackTask):
    """Walking mode: the wheel must not spin, ``q̈_W = −k q̇_W − k_p (q_W − q_W,hold)`` [rad/s²].
    A level-0 constraint when ``wheel_lock`` is not in the level map.

    The position term (``position_gain`` > 0) holds the angle the wheel had when walking began
    (:meth:`hold`): with velocity damping alone every touchdown's small roll adds up (0.8 rad in
    23 steps of ``walking``, MuJoCo), with it the wheel returns (≈ 0.1 rad). ``q`` holds a
    continuous joint as ``(cos, sin)`` at ``wheel_idx_q``.
    """

    name = "wheel_lock"
    size = 1
    hard_when_unlisted = True
    constant_matrix = True

    def __init__(
        self,
        wheel: int,
        wheel_idx_v: int,
        gain: float,
        wheel_idx_q: int | None = None,
        position_gain: float = 0.0,
    ) -> None:
        if position_gain and wheel_idx_q is None:
            raise ValueError("a position-holding wheel lock needs the wheel's index in q")
        self.wheel = wheel
        self.idx_v = int(wheel_idx_v)
        self.idx_q = None if wheel_idx_q is None else int(wheel_idx_q)
        self.gain = gain
        self.position_gain = float(position_gain)
        self.hold_angle: float | None = None  # [rad]

    @classmethod
    def build(cls, robot, config) -> list[StackTask]:  # noqa: ANN001
        idx = robot.wheel_joint_indices
        return [
            cls(
                i,
                robot.actuated_idx_v[idx[i]],
                config.wheel_lock_gain,
                robot.joints[idx[i]].idx_q,
                config.wheel_lock_position_gain,
            )
            for i in range(robot.num_wheels)
        ]

    def active(self, pattern: ContactPattern) -> bool:
        return pattern.wheels_locked

    def angle(self, config: Configuration) -> float:
        """The wheel's joint angle [rad] in (−π, π]."""
        return math.atan2(config.q[self.idx_q + 1], config.q[self.idx_q])

    def hold(self, config: Configuration) -> None:
        """Hold the wheel's current angle from now on."""
        if self.idx_q is not None:
            self.hold_angle = self.angle(config)

    def rows(self, config, refs, A, b) -> None:  # noqa: ANN001
        if A is not None:
            A[0, self.idx_v] = 1.0
        target = -self.gain * config.v[self.idx_v]
        if self.position_gain and self.hold_angle is not None:
            error = (self.angle(config) - self.hold_angle + math.pi) % (2.0 * math.pi) - math.pi
            target -= self.position_gain * error
        b[0] = target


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
    WheelCamberTask,
    BaseYawTask,
    PostureTask,
    ForceRegularizationTask,
    AccelerationRegularizationTask,
)
TASK_NAMES = tuple(cls.name for cls in BUILTIN_TASKS if not cls.hard)  # the config keys
