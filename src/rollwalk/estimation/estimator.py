"""Floating-base state estimator: IMU + leg/wheel kinematic odometry.

What a real robot knows at each tick is :class:`~rollwalk.robot.sensors.SensorReadings` (IMU
quaternion, gyro and accelerometer in the base frame, joint encoders) and which wheels the gait
believes are on the ground. From these alone :class:`StateEstimator` builds a
:class:`~rollwalk.robot.state.RobotState`:

* **Orientation** — the IMU quaternion (world ← base, xyzw), optionally blended with the gyro
  integral (a complementary filter, ``EstimatorConfig.orientation_imu_weight``).
* **Angular velocity** — the gyro, in the base frame (Pinocchio's ``v[3:6]``).
* **Base position and linear velocity** — a linear Kalman filter on the world-frame state
  ``x = [p_base_world, v_base_world]`` (6,), decoupled per world axis (exact for noises that
  are isotropic in the world frame, which is what the configuration offers):

  - prediction with the accelerometer, ``a_world = R f + g``;
  - for each wheel in contact, the rolling-without-slipping constraint of the paper, eq. (16)–(17)
    applied to the contact point ``C = W + r r̂_WC`` with ``r̂_WC = ŷ_W × (ŷ_W × ẑ)``: the
    material point of the wheel at ``C`` does not move, so with ``ω`` from the gyro and ``q̇``
    from the encoders ``v_base_world = −(v_C relative to the base)``. Locked wheels used as point
    feet (walking) obey the same constraint. A wheel the gait calls a contact but that slips or
    is still in the air disagrees with the prediction: beyond ``velocity_robust_sigma`` its noise
    is inflated by ``(d/σ)²`` (Huber-like), beyond ``velocity_gate_sigma`` it is rejected;
  - for each wheel in contact, a pseudo-measurement of the contact point's height. The robot is
    blind to the terrain, so ``height_reference="touchdown"`` (default) holds the height at which
    the wheel touched down (the reset pose counts as a touchdown), and ``"flat"`` assumes the
    ground at ``ground_height``. On uneven ground both are off by the terrain height under the
    wheel (bounded: ≤ the terrain amplitude, not a drift), and the vertical velocity by about
    ``speed × slope`` (the contact point is not straight below the wheel centre there); the
    horizontal velocity is barely affected. x and y are pure odometry and drift slowly.

Timing conventions: the accelerometer reading at tick k is taken as the acceleration over the
step k−1 → k (MuJoCo's, with ``mj_step2`` then ``mj_step1``); the gyro is averaged over the last
two ticks for the orientation prediction.

* **CoM position and velocity** — Pinocchio's ``centerOfMass`` on the estimated ``(q, v)``.

A non-finite sensor reading never reaches the state: the estimator falls back, per sensor group,
on the last valid value (or the gyro integral for a bad quaternion, zero acceleration for a bad
accelerometer), logs a warning, and counts it in :attr:`StateEstimator.num_invalid_readings`.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from rollwalk.constants import GRAVITY
from rollwalk.estimation.config import EstimatorConfig
from rollwalk.robot.model import RobotModel
from rollwalk.robot.state import RobotState
from rollwalk.rotations import rotation_rows_from_quaternion

if TYPE_CHECKING:  # the estimator only reads the dataclass; no simulator is imported at run time
    from rollwalk.robot.sensors import SensorReadings

__all__ = ["EstimatorConfig", "StateEstimator"]

logger = logging.getLogger(__name__)

GRAVITY_Z = -GRAVITY  # [m/s^2] world z component of gravity


class StateEstimator:
    """Base pose/twist, joint state and CoM from raw sensors (see the module docstring).

    Call :meth:`reset` with the known initial configuration, then :meth:`update` once per
    control tick. Not thread-safe: it owns a ``pin.Data``.
    """

    def __init__(self, robot: RobotModel, config: EstimatorConfig | None = None) -> None:
        self.robot = robot
        self.config = config if config is not None else EstimatorConfig()
        self.config.validate()  # fields may have been overridden after construction
        model = robot.pin_model
        self._model = model
        self._data = model.createData()
        self._radius = float(robot.wheel_radius)
        self._wheel_frames = tuple(robot.wheel_frame_ids)
        self._wheel_centres_rel = [[0.0] * 3, [0.0] * 3]  # [m] wheel centre - base, world axes
        # joint-vector (12,) -> q / v scatter indices
        revolute = [k for k, j in enumerate(robot.joints) if j.nq == 1]
        continuous = [k for k, j in enumerate(robot.joints) if j.nq == 2]
        self._revolute_sel = np.array(revolute)
        self._revolute_q = np.array([robot.joints[k].idx_q for k in revolute])
        self._continuous = tuple((k, robot.joints[k].idx_q) for k in continuous)
        self._actuated_v = np.array(robot.actuated_idx_v)
        self._actuated_v_is_slice = bool(np.array_equal(self._actuated_v, 6 + np.arange(robot.num_actuated)))
        # preallocated work arrays: kinematics run with the base at the origin and zero base
        # linear velocity; world positions/velocities then add the filter's p and v.
        self._q_kin = np.zeros(model.nq)
        self._v_kin = np.zeros(model.nv)
        self._joint_shape = (robot.num_actuated,)
        self._last_joint_position = np.zeros(robot.num_actuated)
        self._last_joint_velocity = np.zeros(robot.num_actuated)
        self.num_invalid_readings = 0
        self.num_rejected_measurements = 0
        self._state: RobotState | None = None
        # the filter state, in place: rows p, v (world) and the per-axis covariance entries P00,
        # P01, P11 of (p_i, v_i); _p, _v, _P00, _P01, _P11 are its rows
        self._x = np.zeros((5, 3))
        self._p, self._v, self._P00, self._P01, self._P11 = self._x
        self._contact_height = np.zeros(2)  # [m] held contact-point heights (left, right)
        self._contact_prev = np.ones(2, dtype=bool)
        self._settle_left_s = np.zeros(2)  # [s] of each wheel's touchdown settle window left
        self._contact = np.ones(2, dtype=bool)
        self._meas = np.zeros((2, 3))  # per wheel: base-velocity measurement [m/s], world
        self._has_meas = np.zeros(2, dtype=bool)  # the wheel axis is not vertical
        self._dz = np.zeros(2)  # [m] contact-point height relative to the base
        self._accel = np.zeros(3)
        self._scratch = np.zeros((3, 3))
        from rollwalk.estimation import kernels  # numba code, compiled or loaded here

        self._kalman_step = kernels.kalman_step
        self.reset(robot.nominal_configuration())
        self._warm_up()

    # ------------------------------------------------------------------ lifecycle
    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None, time_s: float = 0.0) -> RobotState:
        """Start from the known configuration ``q0`` (nq,) and velocity ``v0`` (nv,), default rest.

        Returns the corresponding state. The wheel contact heights seen at ``q0`` become the
        touchdown heights of both wheels.
        """
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self._model.nq,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 must be a finite array of shape ({self._model.nq},), got {q0!r}")
        v0 = np.zeros(self._model.nv) if v0 is None else np.asarray(v0, dtype=float)
        if v0.shape != (self._model.nv,) or not np.all(np.isfinite(v0)):
            raise ValueError(f"v0 must be a finite array of shape ({self._model.nv},), got {v0!r}")
        cfg = self.config
        qx, qy, qz, qw = (float(c) for c in q0[3:7] / np.linalg.norm(q0[3:7]))
        self._quat = [qx, qy, qz, qw]
        rot = rotation_rows_from_quaternion(qx, qy, qz, qw)
        vb = v0[0:3]
        self._p[:] = [float(c) for c in q0[0:3]]
        self._v[:] = [rot[0] * vb[0] + rot[1] * vb[1] + rot[2] * vb[2],
                      rot[3] * vb[0] + rot[4] * vb[1] + rot[5] * vb[2],
                      rot[6] * vb[0] + rot[7] * vb[1] + rot[8] * vb[2]]  # fmt: skip
        # per-axis covariance [[P00, P01], [P01, P11]] of (p_i, v_i)
        self._P00[:] = cfg.initial_position_std**2
        self._P01[:] = 0.0
        self._P11[:] = cfg.initial_velocity_std**2
        self._gyro = [float(c) for c in v0[3:6]]
        self._last_joint_position[:] = self.robot.joint_positions(q0)
        self._last_joint_velocity[:] = v0[self._actuated_v]
        self._contact_prev[:] = True
        self._settle_left_s[:] = 0.0
        self._rejected_ticks = 0  # consecutive ticks with every stance wheel rejected
        self._time_s = float(time_s)
        state, offsets = self._kinematics(
            self._last_joint_position, self._last_joint_velocity, list(self._contact_prev)
        )
        heights = [float(self._p[2]) + dz for dz in offsets]
        self._contact_height[:] = (
            heights if cfg.height_reference == "touchdown" else [cfg.ground_height, cfg.ground_height]
        )
        return state

    @property
    def state(self) -> RobotState:
        """The latest estimate."""
        assert self._state is not None
        return self._state

    @property
    def position_std_world(self) -> np.ndarray:
        """(3,) [m] the filter's standard deviation of the base position (world axes)."""
        return np.sqrt(self._P00)

    @property
    def velocity_std_world(self) -> np.ndarray:
        """(3,) [m/s] the filter's standard deviation of the base linear velocity (world axes)."""
        return np.sqrt(self._P11)

    @property
    def contact_height(self) -> tuple[float, float]:
        """[m] (left, right) contact-point heights the z pseudo-measurement holds."""
        return (float(self._contact_height[0]), float(self._contact_height[1]))

    # ------------------------------------------------------------------ one tick
    def update(self, sensors: SensorReadings, wheel_contact: tuple[bool, bool], dt: float) -> RobotState:
        """Fuse one tick of ``sensors`` (a ``SensorReadings``) taken ``dt`` [s] after the last.

        ``wheel_contact`` says which wheels (left, right) the gait believes are on the ground.
        Returns the new :class:`RobotState` (fresh arrays, safe to keep).
        """
        cfg = self.config
        quat = sensors.imu_quaternion_xyzw.tolist()
        gyro = sensors.imu_gyro_base.tolist()
        acc = sensors.imu_accelerometer_base.tolist()
        joint_position = sensors.joint_position
        joint_velocity = sensors.joint_velocity
        if joint_position.shape != self._joint_shape or joint_velocity.shape != self._joint_shape:
            raise ValueError(
                f"joint readings must have shape {self._joint_shape}, got {joint_position.shape} "
                f"and {joint_velocity.shape}"
            )
        time_s = sensors.time_s
        dt = float(dt)
        isfinite = math.isfinite
        valid_imu = all(map(isfinite, quat)) and all(map(isfinite, gyro)) and all(map(isfinite, acc))
        jsum = float(joint_position.dot(joint_position) + joint_velocity.dot(joint_velocity))
        valid = (
            valid_imu
            and isfinite(jsum)
            and isfinite(dt)
            and dt >= 0.0
            and isfinite(time_s)
            and len(quat) == 4
        )
        if valid:
            qn = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]
            valid = 0.25 < qn < 4.0
        if not valid:
            quat, gyro, acc, joint_position, joint_velocity, dt = self._sanitize(
                quat, gyro, acc, joint_position, joint_velocity, dt, time_s
            )
            qn = quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]
        else:
            self._last_joint_position[:] = joint_position
            self._last_joint_velocity[:] = joint_velocity
        gyro_prev = self._gyro  # the previous tick's
        self._gyro = gyro
        self._time_s = float(time_s) if isfinite(time_s) else self._time_s + dt

        # ---- orientation: complementary filter, gyro integral ⊕ IMU quaternion
        s = 1.0 / math.sqrt(qn)
        mx, my, mz, mw = quat[0] * s, quat[1] * s, quat[2] * s, quat[3] * s
        alpha = cfg.orientation_imu_weight
        if alpha < 1.0:
            # the mean of the last two gyro readings: right to first order whether the
            # simulator integrates the rotation with the velocity before or after the step
            g0 = gyro_prev
            mean_gyro = [0.5 * (g0[0] + gyro[0]), 0.5 * (g0[1] + gyro[1]), 0.5 * (g0[2] + gyro[2])]
            px, py, pz, pw = self._quat_after_rotation(mean_gyro, dt)
            if px * mx + py * my + pz * mz + pw * mw < 0.0:  # same hemisphere
                mx, my, mz, mw = -mx, -my, -mz, -mw
            b = 1.0 - alpha
            mx, my, mz, mw = (
                b * px + alpha * mx,
                b * py + alpha * my,
                b * pz + alpha * mz,
                b * pw + alpha * mw,
            )
            s = 1.0 / math.sqrt(mx * mx + my * my + mz * mz + mw * mw)
            mx, my, mz, mw = mx * s, my * s, mz * s, mw * s
        self._quat = [mx, my, mz, mw]
        r = rotation_rows_from_quaternion(mx, my, mz, mw)

        # ---- Kalman prediction with the accelerometer: a_world = R f + g
        a = self._accel
        a[0] = r[0] * acc[0] + r[1] * acc[1] + r[2] * acc[2]
        a[1] = r[3] * acc[0] + r[4] * acc[1] + r[5] * acc[2]
        a[2] = r[6] * acc[0] + r[7] * acc[1] + r[8] * acc[2] + GRAVITY_Z
        qc = cfg.acceleration_noise_density**2
        q00, q01, q11 = qc * dt**3 / 3.0, qc * dt * dt / 2.0, qc * dt

        # ---- kinematics: contact-point velocities relative to the base, contact heights
        contact = self._contact
        contact[0], contact[1] = bool(wheel_contact[0]), bool(wheel_contact[1])
        self._contact_kinematics(joint_position, joint_velocity, gyro)

        # ---- one compiled call (rollwalk.estimation.kernels.kalman_step): the prediction, then
        # the velocity measurements, one per stance wheel, robustly weighted: a wheel whose
        # measurement is d > robust σ from the prediction (worst axis) is probably slipping or
        # not really on the ground; its noise is inflated by (d / robust)², and beyond the gate it
        # is rejected. When *every* stance wheel is rejected for max_rejected_ticks, the estimate
        # is what is wrong: accept them all and widen the velocity covariance to re-lock. Then
        # the contact-height pseudo-measurement on the base height (z axis), for the stance
        # wheels whose velocity was believed, with the same weights.
        try:
            self._rejected_ticks, rejected, finite = self._kalman_step(
                self._x,
                a,
                dt,
                q00,
                q01,
                q11,
                contact,
                self._meas,
                self._has_meas,
                self._dz,
                cfg.kinematic_velocity_noise**2,
                cfg.velocity_gate_sigma**2,
                cfg.velocity_robust_sigma**2,
                cfg.height_reference == "flat",
                self._contact_height,
                self._contact_prev,
                cfg.contact_height_noise**2,
                cfg.touchdown_settle_s,
                self._settle_left_s,
                cfg.max_rejected_ticks,
                self._rejected_ticks,
                self._scratch,
            )
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            from rollwalk.interrupts import reraise_interrupt

            reraise_interrupt(error)
        self.num_rejected_measurements += rejected

        if not finite:  # cannot happen on finite input; never NaN out
            logger.warning("state estimator: non-finite filter state, keeping the last estimate")
            self.num_invalid_readings += 1
            last = self.state
            self._p[:] = last.q[0:3]
            self._v[:] = last.base_linear_velocity_world
            self._P00[:], self._P01[:], self._P11[:] = 1.0, 0.0, 1.0
            return last
        return self._output([bool(contact[0]), bool(contact[1])], r)

    # ------------------------------------------------------------------ internals
    def _quat_after_rotation(self, gyro: list[float], dt: float) -> tuple[float, float, float, float]:
        """The previous orientation advanced by the base-frame rotation ``gyro · dt``."""
        x, y, z, w = self._quat
        wx, wy, wz = gyro[0] * dt, gyro[1] * dt, gyro[2] * dt
        angle = math.sqrt(wx * wx + wy * wy + wz * wz)
        if angle < 1e-12:
            return x, y, z, w
        sh = math.sin(0.5 * angle) / angle
        dx, dy, dz, dw = wx * sh, wy * sh, wz * sh, math.cos(0.5 * angle)
        return (  # q ⊗ dq (rotation in the base frame)
            w * dx + x * dw + y * dz - z * dy,
            w * dy - x * dz + y * dw + z * dx,
            w * dz + x * dy - y * dx + z * dw,
            w * dw - x * dx - y * dy - z * dz,
        )

    def _sanitize(self, quat, gyro, acc, joint_position, joint_velocity, dt, time_s):  # noqa: ANN001, ANN202
        """Replace each non-finite sensor group by its fallback; warn (rate-limited) and count."""
        self.num_invalid_readings += 1
        n = self.num_invalid_readings
        bad = []
        isfinite = math.isfinite
        if not isfinite(time_s):
            bad.append("time")
        if not (isfinite(dt) and dt >= 0.0):
            bad.append("dt")
            dt = 0.0
        if len(gyro) != 3 or not all(map(isfinite, gyro)):
            bad.append("gyro")
            gyro = list(self._gyro)
        if len(acc) != 3 or not all(map(isfinite, acc)):
            bad.append("accelerometer")
            x, y, z, w = self._quat  # zero acceleration: a specific force that cancels gravity
            r = rotation_rows_from_quaternion(x, y, z, w)
            acc = [-r[6] * GRAVITY_Z, -r[7] * GRAVITY_Z, -r[8] * GRAVITY_Z]
        qn = sum(c * c for c in quat) if len(quat) == 4 and all(map(isfinite, quat)) else 0.0
        if not 0.25 < qn < 4.0:
            bad.append("imu quaternion")
            quat = list(self._quat_after_rotation(gyro, dt))
        jp = np.asarray(joint_position, dtype=float)
        jv = np.asarray(joint_velocity, dtype=float)
        for name, values, last in (
            ("joint position", jp, self._last_joint_position),
            ("joint velocity", jv, self._last_joint_velocity),
        ):
            ok = np.isfinite(values)
            if not ok.all():
                bad.append(name)
            last[ok] = values[ok]
        if n == 1 or n % 1000 == 0:
            logger.warning(
                "state estimator: non-finite or invalid %s at t=%.3f s; using the last valid values "
                "(%d invalid readings so far)", ", ".join(bad) or "reading", self._time_s + dt, n,
            )  # fmt: skip
        return quat, gyro, acc, self._last_joint_position, self._last_joint_velocity, dt

    def _load_kinematics(self, joint_position: np.ndarray, joint_velocity: np.ndarray, gyro) -> None:  # noqa: ANN001
        q, v = self._q_kin, self._v_kin
        q[3:7] = self._quat
        q[self._revolute_q] = joint_position[self._revolute_sel]
        for k, iq in self._continuous:
            angle = float(joint_position[k])
            q[iq] = math.cos(angle)
            q[iq + 1] = math.sin(angle)
        v[3:6] = gyro
        if self._actuated_v_is_slice:
            v[6:] = joint_velocity
        else:
            v[self._actuated_v] = joint_velocity
        pin.forwardKinematics(self._model, self._data, q, v)

    def _contact_kinematics(self, joint_position, joint_velocity, gyro) -> None:  # noqa: ANN001
        """Per wheel, into ``_meas`` (2, 3) and ``_dz`` (2,): base-velocity measurement (world)
        and contact-point height above the base; ``_has_meas`` is False for a wheel whose axis is
        vertical (no defined contact point). Also stores the wheel centres relative to the base
        (world axes) for the output.
        """
        self._load_kinematics(joint_position, joint_velocity, gyro)
        model, data, radius = self._model, self._data, self._radius
        meas, has_meas, dz = self._meas, self._has_meas, self._dz
        centres = self._wheel_centres_rel
        for k in (0, 1):
            fid = self._wheel_frames[k]
            h = pin.updateFramePlacement(model, data, fid).homogeneous.tolist()
            row0, row1, row2 = h[0], h[1], h[2]
            centres[k] = [row0[3], row1[3], row2[3]]
            yx, yy, yz = row0[1], row1[1], row2[1]  # wheel axis ŷ_W, world axes
            horiz = 1.0 - yz * yz
            has_meas[k] = horiz >= 1e-6
            if not has_meas[k]:
                continue
            # r̂_WC = ŷ × (ŷ × ẑ) = ŷ (ŷ·ẑ) − ẑ, of norm sqrt(1 − ŷz²)          # eq. (16)-(17)
            s = radius / math.sqrt(horiz)
            rx, ry, rz = yx * yz * s, yy * yz * s, (yz * yz - 1.0) * s  # r_WC [m], world axes
            lx, ly, lz, ax, ay, az = pin.getFrameVelocity(
                model, data, fid, pin.LOCAL_WORLD_ALIGNED
            ).vector.tolist()
            # v_C = v_W + ω_W × r_WC (base linear velocity excluded); v_C = 0 ⇒ v_base = −v_C
            meas[k] = (-(lx + ay * rz - az * ry), -(ly + az * rx - ax * rz), -(lz + ax * ry - ay * rx))
            dz[k] = row2[3] + rz

    def _kinematics(self, joint_position, joint_velocity, contact):  # noqa: ANN001, ANN202
        """Reset helper: run kinematics at the current estimate; returns (state, contact heights)."""
        self._contact_kinematics(joint_position, joint_velocity, self._gyro)
        dz = [float(d) if has else None for d, has in zip(self._dz, self._has_meas, strict=True)]
        x, y, z, w = self._quat
        state = self._output(contact, rotation_rows_from_quaternion(x, y, z, w))
        return state, [d if d is not None else 0.0 for d in dz]

    def _warm_up(self) -> None:
        """Compile the Kalman step, or load it from the cache, now rather than in the first tick
        (on copies: the filter state is left as it is)."""
        self._kalman_step(
            self._x.copy(), self._accel, 0.0, 0.0, 0.0, 0.0, self._contact, self._meas, self._has_meas,
            self._dz, 1.0, 1.0, 1.0, False, self._contact_height.copy(), self._contact_prev.copy(), 1.0,
            0.0, self._settle_left_s.copy(), 1, 0, self._scratch,
        )  # fmt: skip

    def _output(self, contact: list[bool], r: tuple[float, ...]) -> RobotState:
        """Assemble the RobotState from the filter and the kinematics last computed."""
        model, data = self._model, self._data
        pin.centerOfMass(model, data, pin.VELOCITY, False)
        p, v = self._p.tolist(), self._v.tolist()
        p_arr = self._p.copy()
        v_arr = self._v.copy()
        q = self._q_kin.copy()
        q[0:3] = p_arr
        vel = self._v_kin.copy()
        vel[0] = r[0] * v[0] + r[3] * v[1] + r[6] * v[2]  # base frame: Rᵀ v_world
        vel[1] = r[1] * v[0] + r[4] * v[1] + r[7] * v[2]
        vel[2] = r[2] * v[0] + r[5] * v[1] + r[8] * v[2]
        g = self._gyro
        omega_world = np.array(
            (
                r[0] * g[0] + r[1] * g[1] + r[2] * g[2],
                r[3] * g[0] + r[4] * g[1] + r[5] * g[2],
                r[6] * g[0] + r[7] * g[1] + r[8] * g[2],
            )
        )
        com_world = data.com[0] + p_arr
        com_velocity_world = data.vcom[0] + v_arr
        # k_G: invariant to the base translation and to a common linear velocity, so the
        # kinematics relative to the base (q_kin, v_kin) give the world value
        angular_momentum = pin.computeCentroidalMomentum(model, data).angular.copy()
        (c0, c1) = self._wheel_centres_rel
        px, py, pz = p
        wheels = np.array(((c0[0] + px, c0[1] + py, c0[2] + pz), (c1[0] + px, c1[1] + py, c1[2] + pz)))
        state = RobotState(
            time_s=self._time_s,
            q=q,
            v=vel,
            com_position_world=com_world,
            com_velocity_world=com_velocity_world,
            base_linear_velocity_world=v_arr,
            base_angular_velocity_world=omega_world,
            wheel_centre_position_world=wheels,
            wheel_contact=np.array(contact, dtype=bool),
            centroidal_angular_momentum_world=angular_momentum,
        )
        self._state = state
        return state
