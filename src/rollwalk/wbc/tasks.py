"""Whole-body control tasks (eq. 21–22): each one only returns its matrices.

Decision vector ``ξ = [q̈ (nv), λ_left (3), λ_right (3), μ_left (2), μ_right (2)]`` (see
:func:`num_variables`): a 3-D force at each wheel's contact point and the two moments a line
contact across the tyre can carry (about the wheel heading and about the ground normal,
:class:`rollwalk.wbc.constraints.LineContact`). Point-contact patterns use only the first
``nv + 6`` entries (the rows here are built full width; the controller narrows them); a wheel in
the air has its force (and moments) pinned to zero by level-0 constraints.

A motion task ``T`` has a Jacobian ``J_T`` (k, nv) and a drift ``J̇_T q̇`` (k,) (eq. 22); the
commanded task acceleration (eq. 21) is ``ẍ_c = K_P E(x*, x) + K_D (ẋ* − ẋ) + ẍ*``, and the
task is the equality ``[J_T 0] ξ = ẍ_c − J̇_T q̇``. ``velocity`` = ``J_T q̇`` is what the finite
difference harness checks against ``d/dt`` of ``position`` (or of the rotation, for orientation).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from rollwalk.references import TaskReferences
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.hqp import Equality

NUM_WHEELS = 2
NUM_FORCES = 3 * NUM_WHEELS  # force entries of ξ
NUM_MOMENTS = 2 * NUM_WHEELS  # moment entries of ξ (roll about ĥ, yaw about n, per wheel)


def num_variables(nv: int) -> int:
    """Size of ξ: joint accelerations, one 3-D force and two moments per wheel."""
    return nv + NUM_FORCES + NUM_MOMENTS


def force_slice(nv: int, wheel: int) -> slice:
    """Where the force (3,) [N] of ``wheel`` (0 left, 1 right) sits in ξ."""
    return slice(nv + 3 * wheel, nv + 3 * wheel + 3)


def moment_slice(nv: int, wheel: int) -> slice:
    """Where the moments (2,) [N m] of ``wheel`` sit in ξ: about its heading ĥ, about the normal."""
    return slice(nv + NUM_FORCES + 2 * wheel, nv + NUM_FORCES + 2 * wheel + 2)


class MotionTask:
    """Base class of acceleration-level tasks: subclasses define ``jacobian``, ``drift`` and
    ``desired_acceleration``; :meth:`compute` turns them into an :class:`Equality` over ξ."""

    name = "motion"

    def jacobian(self, config: Configuration) -> np.ndarray:  # (k, nv)
        raise NotImplementedError

    def drift(self, config: Configuration) -> np.ndarray:  # (k,) J̇ q̇
        raise NotImplementedError

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        raise NotImplementedError

    def velocity(self, config: Configuration) -> np.ndarray:
        """Task velocity ``J_T q̇`` (k,)."""
        return self.jacobian(config) @ config.v

    _force_zeros: dict[int, np.ndarray] = {}  # (k, 10) zero blocks, shared and never written

    def compute(self, config: Configuration, refs: TaskReferences) -> Equality:
        J = self.jacobian(config)
        k = J.shape[0]
        zeros = MotionTask._force_zeros.get(k)
        if zeros is None:
            zeros = MotionTask._force_zeros[k] = np.zeros((k, NUM_FORCES + NUM_MOMENTS))
        A = np.concatenate((J, zeros), axis=1)
        return Equality(A, self.desired_acceleration(config, refs) - self.drift(config))

    def fill(self, config: Configuration, refs: TaskReferences, A: np.ndarray, b: np.ndarray) -> None:
        """:meth:`compute` in place: ``A[:, :nv]`` (k, n) and ``b`` (k,) views of a preallocated
        level; the force columns of ``A`` must already be zero (they are never written)."""
        A[:, : config.nv] = self.jacobian(config)
        np.subtract(self.desired_acceleration(config, refs), self.drift(config), out=b)


class ComTask(MotionTask):
    """CoM tracking (eq. 21–22 with J_T = J_com): gains ``kp`` [1/s²], ``kd`` [1/s] per axis."""

    name = "com"

    def __init__(self, kp: np.ndarray | float, kd: np.ndarray | float) -> None:
        self.kp = np.broadcast_to(np.asarray(kp, float), (3,)).copy()
        self.kd = np.broadcast_to(np.asarray(kd, float), (3,)).copy()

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

    def fill(self, config: Configuration, refs: TaskReferences, A: np.ndarray, b: np.ndarray) -> None:
        A[:, : config.nv] = config.com_jacobian
        kp, kd = self.kp.tolist(), self.kd.tolist()
        p, v, d = config._com_buffer.tolist()  # position, velocity, drift
        pr = np.asarray(refs.com_position_world, float).tolist()
        vr = np.asarray(refs.com_velocity_world, float).tolist()
        ar = np.asarray(refs.com_acceleration_world, float).tolist()
        b[:] = [(kp[j] * (pr[j] - p[j]) + kd[j] * (vr[j] - v[j]) + ar[j]) - d[j] for j in range(3)]


class BaseOrientationTask(MotionTask):
    """Base orientation: ``E = log₃(R* Rᵀ)`` (world frame) [rad], angular velocity in the world."""

    name = "base_orientation"

    def __init__(self, kp: np.ndarray | float, kd: np.ndarray | float) -> None:
        self.kp = np.broadcast_to(np.asarray(kp, float), (3,)).copy()
        self.kd = np.broadcast_to(np.asarray(kd, float), (3,)).copy()

    def rotation(self, config: Configuration) -> np.ndarray:
        return config.base_rotation

    def jacobian(self, config: Configuration) -> np.ndarray:
        return config.base_angular_jacobian

    def drift(self, config: Configuration) -> np.ndarray:
        return config.base_angular_drift

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        error = pin.log3(refs.base_rotation_world @ config.base_rotation.T)
        return self.kp * error + self.kd * (refs.base_angular_velocity_world - config.base_angular_velocity)

    def fill(self, config: Configuration, refs: TaskReferences, A: np.ndarray, b: np.ndarray) -> None:
        A[:, : config.nv] = config.base_angular_jacobian
        e = pin.log3(refs.base_rotation_world @ config.base_rotation.T).tolist()
        kp, kd = self.kp.tolist(), self.kd.tolist()
        wr = np.asarray(refs.base_angular_velocity_world, float).tolist()
        w = config.base_angular_velocity.tolist()
        d = config.base_angular_drift.tolist()
        b[:] = [(kp[j] * e[j] + kd[j] * (wr[j] - w[j])) - d[j] for j in range(3)]


class BaseYawTask(BaseOrientationTask):
    """The world-z row of :class:`BaseOrientationTask` (heading): a rolling stance wheel turns
    with the base, and at speed a small yaw error becomes a large lateral velocity, so the
    heading is kept at a higher priority than roll and pitch in single support."""

    name = "base_yaw"

    def jacobian(self, config: Configuration) -> np.ndarray:  # (1, nv)
        return config.base_angular_jacobian[2:3]

    def drift(self, config: Configuration) -> np.ndarray:
        return config.base_angular_drift[2:3]

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return super().desired_acceleration(config, refs)[2:3]

    fill = MotionTask.fill  # one row: not BaseOrientationTask's three


class WheelCentreTask(MotionTask):
    """Wheel-centre W position tracking on the first ``num_axes`` world axes: 3 (x, y, z) for a
    swing wheel, 2 (x, y) for a stance wheel, whose height the ground fixes."""

    def __init__(self, wheel: int, kp: float, kd: float, num_axes: int = 3) -> None:
        self.wheel = wheel
        self.axes = slice(0, num_axes)  # (x, y, z) or (x, y)
        self.kp = float(kp)
        self.kd = float(kd)
        self.name = f"wheel_centre_{'left' if wheel == 0 else 'right'}"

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

    def fill(self, config: Configuration, refs: TaskReferences, A: np.ndarray, b: np.ndarray) -> None:
        i, ax = self.wheel, self.axes
        A[:, : config.nv] = config.wheel_jacobian[i, ax]
        kp, kd, k = self.kp, self.kd, ax.stop
        p = config.wheel_position[i].tolist()
        v = config.wheel_velocity[i].tolist()
        d = config.wheel_drift[i].tolist()
        pr = refs.wheel_centre_position_world[i].tolist()
        vr = refs.wheel_centre_velocity_world[i].tolist()
        ar = refs.wheel_centre_acceleration_world[i].tolist()
        # the same float operations as desired_acceleration − drift, on Python floats
        b[:] = [(kp * (pr[j] - p[j]) + kd * (vr[j] - v[j]) + ar[j]) - d[j] for j in range(k)]


class WheelHeadingTask(MotionTask):
    """Wheel heading: the world-x component of the wheel axle ``ŷ_W`` toward 0 (the wheel
    plane parallel to the world x-z plane, the paper's no-steering assumption, Section III-A).

    ``ŷ̇ = ω × ŷ`` gives ``d(ŷ_x)/dt = ŷ_z ω_y − ŷ_y ω_z`` (the spin about ŷ drops out), so the
    Jacobian is ``ŷ_z J_ω,y − ŷ_y J_ω,z`` (1, nv) and the drift ``(α_drift × ŷ + ω × (ω × ŷ))_x``.
    A rolling wheel goes where it heads: at 4.5 m/s a 0.05 rad heading error is 0.22 m/s sideways.
    """

    def __init__(self, wheel: int, kp: float, kd: float) -> None:
        self.wheel = wheel
        self.kp = float(kp)
        self.kd = float(kd)
        self.name = f"wheel_heading_{'left' if wheel == 0 else 'right'}"

    def position(self, config: Configuration) -> np.ndarray:
        return config.wheel_axis[self.wheel, 0:1].copy()

    def jacobian(self, config: Configuration) -> np.ndarray:
        y = config.wheel_axis[self.wheel]
        J = config.wheel_jacobian[self.wheel]
        return (y[2] * J[4] - y[1] * J[5])[None, :]

    def drift(self, config: Configuration) -> np.ndarray:
        # (α × ŷ + ω × (ω × ŷ))_x in plain floats (three np.cross calls cost ~40 µs)
        y0, y1, y2 = config.wheel_axis[self.wheel].tolist()
        w0, w1, w2 = config.wheel_angular_velocity[self.wheel].tolist()
        _, _, _, a0, a1, a2 = config.wheel_drift[self.wheel].tolist()
        c1, c2 = w2 * y0 - w0 * y2, w0 * y1 - w1 * y0  # (ω × ŷ)_y, (ω × ŷ)_z
        return np.array([(a1 * y2 - a2 * y1) + (w1 * c2 - w2 * c1)])

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        y = config.wheel_axis[self.wheel]
        rate = float((self.jacobian(config) @ config.v)[0])
        return np.array([self.kp * (0.0 - y[0]) - self.kd * rate])

    def fill(self, config: Configuration, refs: TaskReferences, A: np.ndarray, b: np.ndarray) -> None:
        i = self.wheel
        J = config.wheel_jacobian[i]
        y0, y1, y2 = config.wheel_axis[i].tolist()
        row = A[0, : config.nv]
        np.multiply(J[4], y2, out=row)
        row -= y1 * J[5]
        rate = float(row @ config.v)
        # drift() inlined
        w0, w1, w2 = config.wheel_angular_velocity[i].tolist()
        _, _, _, a0, a1, a2 = config.wheel_drift[i].tolist()
        c1, c2 = w2 * y0 - w0 * y2, w0 * y1 - w1 * y0
        drift = (a1 * y2 - a2 * y1) + (w1 * c2 - w2 * c1)
        b[0] = (self.kp * (0.0 - y0) - self.kd * rate) - drift


class WheelCamberTask(MotionTask):
    """Wheel camber: the world-z component of the wheel axle ``ŷ_W`` toward 0 (the wheel plane
    vertical). ``d(ŷ_z)/dt = ω_x ŷ_y − ω_y ŷ_x``: Jacobian ``ŷ_y J_ω,x − ŷ_x J_ω,y`` (1, nv),
    drift ``(α_drift × ŷ + ω × (ω × ŷ))_z``.

    Nothing else fixes the camber in single support (the ankle roll is the leg's fifth joint
    for four wheel-centre and heading rows): the swing wheels tilted 0.3–0.47 (axle z) in the
    air and landed on their rims, and the ±0.26 rad ankle rolls ran into their limits.
    """

    def __init__(self, wheel: int, kp: float, kd: float) -> None:
        self.wheel = wheel
        self.kp = float(kp)
        self.kd = float(kd)
        self.name = f"wheel_camber_{'left' if wheel == 0 else 'right'}"

    def position(self, config: Configuration) -> np.ndarray:
        return config.wheel_axis[self.wheel, 2:3].copy()

    def jacobian(self, config: Configuration) -> np.ndarray:
        y = config.wheel_axis[self.wheel]
        J = config.wheel_jacobian[self.wheel]
        return (y[1] * J[3] - y[0] * J[4])[None, :]

    def drift(self, config: Configuration) -> np.ndarray:
        y0, y1, y2 = config.wheel_axis[self.wheel].tolist()
        w0, w1, w2 = config.wheel_angular_velocity[self.wheel].tolist()
        _, _, _, a0, a1, a2 = config.wheel_drift[self.wheel].tolist()
        c0, c1 = w1 * y2 - w2 * y1, w2 * y0 - w0 * y2  # (ω × ŷ)_x, (ω × ŷ)_y
        return np.array([(a0 * y1 - a1 * y0) + (w0 * c1 - w1 * c0)])

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        y = config.wheel_axis[self.wheel]
        rate = float((self.jacobian(config) @ config.v)[0])
        return np.array([self.kp * (0.0 - y[2]) - self.kd * rate])

    def fill(self, config: Configuration, refs: TaskReferences, A: np.ndarray, b: np.ndarray) -> None:
        i = self.wheel
        J = config.wheel_jacobian[i]
        y0, y1, y2 = config.wheel_axis[i].tolist()
        row = A[0, : config.nv]
        np.multiply(J[3], y1, out=row)
        row -= y0 * J[4]
        rate = float(row @ config.v)
        # drift() inlined
        w0, w1, w2 = config.wheel_angular_velocity[i].tolist()
        _, _, _, a0, a1, a2 = config.wheel_drift[i].tolist()
        c0, c1 = w1 * y2 - w2 * y1, w2 * y0 - w0 * y2
        drift = (a0 * y1 - a1 * y0) + (w0 * c1 - w1 * c0)
        b[0] = (self.kp * (0.0 - y2) - self.kd * rate) - drift


class WheelRimSpeedTask(MotionTask):
    """Swing wheel spin matched to its travel: the forward velocity of the wheel-body point at
    the bottom of the rim (``C``, eq. 16) toward 0, ``ẍ_C = −k ẋ_C``. A wheel that lands with
    that velocity rolls on at once instead of skidding (at 4.5 m/s an unspun wheel slips
    ≈ 1 m/s in PyBullet on landing). The leg's motion enters through ``J_C`` too, but only the
    wheel joint is free once the centre is tracked, so it is what this task sets."""

    def __init__(self, wheel: int, kd: float) -> None:
        self.wheel = wheel
        self.kd = float(kd)
        self.name = f"rim_speed_{'left' if wheel == 0 else 'right'}"

    def jacobian(self, config: Configuration) -> np.ndarray:  # (1, nv)
        return config.contact_jacobian[self.wheel, 0:1]

    def drift(self, config: Configuration) -> np.ndarray:
        return config.contact_drift[self.wheel, 0:1]

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        return -self.kd * (config.contact_jacobian[self.wheel, 0:1] @ config.v)


class PostureTask(MotionTask):
    """Joint posture regularisation toward ``refs.posture_joint_positions`` (or the nominal
    posture) on the joints in ``joint_indices`` (joint-vector positions; wheels excluded by the
    controller, their angle is free)."""

    name = "posture"

    def __init__(self, robot, joint_indices: np.ndarray, kp: float, kd: float) -> None:
        self.joint_indices = np.asarray(joint_indices)
        self.idx_v = robot.actuated_idx_v[self.joint_indices]
        self.idx_q = np.array([robot.joints[k].idx_q for k in self.joint_indices])
        assert all(robot.joints[k].nq == 1 for k in self.joint_indices), "posture on revolute joints only"
        self.nominal = robot.nominal_joint_positions()
        self.kp = float(kp)
        self.kd = float(kd)
        self._J = np.zeros((len(self.idx_v), robot.nv))
        self._J[np.arange(len(self.idx_v)), self.idx_v] = 1.0
        self._A = np.zeros((len(self.idx_v), num_variables(robot.nv)))
        self._A[:, : robot.nv] = self._J
        self._zeros = np.zeros(len(self.idx_v))

    def position(self, config: Configuration) -> np.ndarray:
        return config.q[self.idx_q]

    def jacobian(self, config: Configuration) -> np.ndarray:
        return self._J

    def drift(self, config: Configuration) -> np.ndarray:
        return self._zeros

    def desired_acceleration(self, config: Configuration, refs: TaskReferences) -> np.ndarray:
        target = self.nominal if refs.posture_joint_positions is None else refs.posture_joint_positions
        return self.kp * (target[self.joint_indices] - config.q[self.idx_q]) - self.kd * config.v[self.idx_v]

    def compute(self, config: Configuration, refs: TaskReferences) -> Equality:
        return Equality(self._A, self.desired_acceleration(config, refs))  # constant A, no drift

    constant_matrix = True  # fill() writes only b: the caller sets A once (from compute)

    def fill(self, config: Configuration, refs: TaskReferences, A: np.ndarray, b: np.ndarray) -> None:
        b[:] = self.desired_acceleration(config, refs)


class JointTorqueTask:
    """Minimum torque on the joints ``joint_indices`` (e.g. the swing wheel's spin), through
    eq. (15b): ``τ = M_τ q̈ + h_τ − J_C,τᵀ λ``, i.e. ``[M_τ, −J_C,τᵀ] ξ = −h_τ``."""

    name = "joint_torque"

    def __init__(self, robot, joint_indices: np.ndarray, name: str = "joint_torque") -> None:
        self.idx_v = robot.actuated_idx_v[np.asarray(joint_indices)]
        self.name = name

    def compute(self, config: Configuration, refs: TaskReferences | None = None) -> Equality:
        nv = config.nv
        A = np.zeros((len(self.idx_v), num_variables(nv)))
        A[:, :nv] = config.M[self.idx_v]
        for i in range(NUM_WHEELS):
            A[:, force_slice(nv, i)] = -config.contact_jacobian[i][:, self.idx_v].T
            A[:, moment_slice(nv, i)] = -config.moment_jacobian[i][:, self.idx_v].T
        return Equality(A, -config.h[self.idx_v])

    def fill(self, config: Configuration, refs: TaskReferences | None, A: np.ndarray, b: np.ndarray) -> None:
        nv = config.nv
        idx = self.idx_v
        A[:, :nv] = config.M[idx]
        np.negative(
            config.contact_jacobian[:, :, idx].reshape(NUM_FORCES, -1).T, out=A[:, nv : nv + NUM_FORCES]
        )
        if A.shape[1] > nv + NUM_FORCES:  # the moment block (line-contact patterns only)
            np.negative(
                config.moment_jacobian[:, :, idx].reshape(NUM_MOMENTS, -1).T, out=A[:, nv + NUM_FORCES :]
            )
        np.negative(config.h[idx], out=b)


class ForceRegularizationTask:
    """Contact forces toward an even share of the weight on the stance wheels, contact moments
    toward zero (small weight)."""

    name = "force_regularization"

    def __init__(self, total_weight_n: float) -> None:
        self.total_weight_n = total_weight_n  # [N] m g
        self._A: np.ndarray | None = None

    def compute(self, config: Configuration, refs: TaskReferences) -> Equality:
        nv = config.nv
        if self._A is None:  # constant
            self._A = np.zeros((NUM_FORCES + NUM_MOMENTS, num_variables(nv)))
            self._A[:, nv:] = np.eye(NUM_FORCES + NUM_MOMENTS)
        A = self._A
        b = np.zeros(NUM_FORCES + NUM_MOMENTS)
        contact = refs.wheel_contact
        n_contact = max(sum(contact), 1)
        for i in range(NUM_WHEELS):
            if contact[i]:
                b[3 * i + 2] = self.total_weight_n / n_contact
        return Equality(A, b)

    constant_matrix = True
    constant_rows = True  # A and b fixed for a contact pattern: the caller writes them once

    def fill(self, config: Configuration, refs: TaskReferences, A: np.ndarray, b: np.ndarray) -> None:
        b[:] = self.compute(config, refs).b


class AccelerationRegularizationTask:
    """``q̈ = −k_d q̇`` on all joints (small weight): makes the last level strictly convex and
    damps motions no other task constrains."""

    name = "acceleration_regularization"

    def __init__(self, kd: float = 0.0) -> None:
        self.kd = kd
        self._rows: Equality | None = None

    def compute(self, config: Configuration, refs: TaskReferences | None = None) -> Equality:
        nv = config.nv
        if self._rows is None:  # constant A
            A = np.zeros((nv, num_variables(nv)))
            A[:, :nv] = np.eye(nv)
            self._rows = Equality(A, np.zeros(nv))
        if self.kd == 0.0:
            return self._rows
        return Equality(self._rows.A, -self.kd * config.v)

    constant_matrix = True

    @property
    def constant_rows(self) -> bool:
        return self.kd == 0.0

    def fill(self, config: Configuration, refs: TaskReferences | None, A: np.ndarray, b: np.ndarray) -> None:
        if self.kd == 0.0:
            b.fill(0.0)
        else:
            np.multiply(config.v, -self.kd, out=b)
