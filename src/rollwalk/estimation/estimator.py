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
from rollwalk.rotations import quaternion_after_rotation, rotation_rows_from_quaternion

if TYPE_CHECKING:  # the estimator only reads the dataclass; no simulator is imported at run time
    from rollwalk.robot.sensors import SensorReadings

__all__ = ["EstimatorConfig", "StateEstimator"]

logger = logging.getLogger(__name__)

GRAVITY_Z = -GRAVITY  # [m/s^2] world z component of gravity
_LWA = pin.LOCAL_WORLD_ALIGNED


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
        self._wheel_centres_rel = np.zeros((2, 3))  # [m] wheel centre - base, world axes
        # joint-vector (12,) -> q / v scatter indices
        revolute = [k for k, j in enumerate(robot.joints) if j.nq == 1]
        continuous = [k for k, j in enumerate(robot.joints) if j.nq == 2]
        self._revolute_sel = np.array(revolute, dtype=np.int64)
        self._revolute_q = np.array([robot.joints[k].idx_q for k in revolute], dtype=np.int64)
        self._continuous = np.array([(k, robot.joints[k].idx_q) for k in continuous], dtype=np.int64).reshape(
            -1, 2
        )
        self._actuated_v = np.array(robot.actuated_idx_v, dtype=np.int64)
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
        self._quat = np.array([0.0, 0.0, 0.0, 1.0])  # the orientation estimate (xyzw)
        self._gyro = np.zeros(3)  # [rad/s] the last gyro reading (base frame)
        self._rotation_rows = np.zeros(9)  # R of _quat, row-major
        self._state_size = model.nq + model.nv + 21  # the arrays of a RobotState (kernels.state_output)
        c = self.config
        # the filter's parameters, as the kernels take them (powers taken here, in Python)
        self._filter_parameters = (
            c.kinematic_velocity_noise**2,
            c.velocity_gate_sigma**2,
            c.velocity_robust_sigma**2,
            c.height_reference == "flat",
            c.contact_height_noise**2,
            c.touchdown_settle_s,
            c.max_rejected_ticks,
        )
        from rollwalk.estimation import kernels  # numba code, compiled or loaded here

        self._contact_measurements = kernels.contact_measurements
        self._views = self._views_of_data()
        self._orientation_step = kernels.orientation_step
        self._correct = kernels.correct
        self._load_kinematics = kernels.load_kinematics
        self.reset(robot.nominal_configuration())  # compiles (or loads) correct, load_kinematics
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
        self._quat[:] = (qx, qy, qz, qw)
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
        self._gyro[:] = [float(c) for c in v0[3:6]]
        self._last_joint_position[:] = self.robot.joint_positions(q0)
        self._last_joint_velocity[:] = v0[self._actuated_v]
        self._contact_prev[:] = True
        self._settle_left_s[:] = 0.0
        self._rejected_ticks = 0  # consecutive ticks with every stance wheel rejected
        self._time_s = float(time_s)
        state, offsets = self._kinematics(list(self._contact_prev))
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

        Two compiled calls (:mod:`rollwalk.estimation.kernels`) around the Pinocchio calls:
        ``orientation_step`` (the readings' validity, the orientation, the world acceleration,
        the kinematics' ``(q, v)``), then ``correct`` (the contact measurements, the Kalman
        step, the state's arrays).
        """
        cfg = self.config
        joint_position = sensors.joint_position
        joint_velocity = sensors.joint_velocity
        if joint_position.shape != self._joint_shape or joint_velocity.shape != self._joint_shape:
            raise ValueError(
                f"joint readings must have shape {self._joint_shape}, got {joint_position.shape} "
                f"and {joint_velocity.shape}"
            )
        time_s = sensors.time_s
        dt = float(dt)
        f64 = np.ascontiguousarray  # the kernels take C-ordered float arrays (no copy if they are)
        quat = f64(sensors.imu_quaternion_xyzw, dtype=float)
        gyro = f64(sensors.imu_gyro_base, dtype=float)
        acc = f64(sensors.imu_accelerometer_base, dtype=float)
        joint_position = f64(joint_position, dtype=float)
        joint_velocity = f64(joint_velocity, dtype=float)
        time_f = float(time_s)
        step = self._orientation_step
        alpha = cfg.orientation_imu_weight
        args = (
            self._quat, self._gyro, self._last_joint_position, self._last_joint_velocity, self._q_kin,
            self._v_kin, self._revolute_q, self._revolute_sel, self._continuous, self._actuated_v,
            self._accel, self._rotation_rows,
        )  # fmt: skip
        try:
            if not step(quat, gyro, acc, joint_position, joint_velocity, dt, time_f, True, alpha, *args):
                # ---- a non-finite or invalid reading: each bad group by its fallback
                quat, gyro, acc, joint_position, joint_velocity, dt = self._sanitize(
                    quat.tolist(), gyro.tolist(), acc.tolist(), joint_position, joint_velocity, dt, time_s
                )
                quat, gyro, acc = (np.array(x, dtype=float) for x in (quat, gyro, acc))
                step(quat, gyro, acc, joint_position, joint_velocity, dt, time_f, False, alpha, *args)
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            from rollwalk.interrupts import reraise_interrupt

            reraise_interrupt(error)
        self._time_s = time_f if math.isfinite(time_f) else self._time_s + dt

        # ---- Kalman prediction noise of this dt (powers in Python: the kernels' floats)
        qc = cfg.acceleration_noise_density**2
        q00, q01, q11 = qc * dt**3 / 3.0, qc * dt * dt / 2.0, qc * dt
        contact = self._contact
        contact[0], contact[1] = bool(wheel_contact[0]), bool(wheel_contact[1])
        state, rejected, finite = self._correct_and_output(True, dt, q00, q01, q11)
        self.num_rejected_measurements += rejected
        if not finite:  # cannot happen on finite input; never NaN out
            logger.warning("state estimator: non-finite filter state, keeping the last estimate")
            self.num_invalid_readings += 1
            last = self.state
            self._p[:] = last.q[0:3]
            self._v[:] = last.base_linear_velocity_world
            self._P00[:], self._P01[:], self._P11[:] = 1.0, 0.0, 1.0
            return last
        return state

    def _correct_and_output(self, filter_step: bool, dt: float, q00: float, q01: float, q11: float):  # noqa: ANN202
        """The Pinocchio calls at the loaded kinematics, then ``kernels.correct``: the contact
        measurements, the Kalman step (``filter_step``; a robustly weighted velocity measurement
        per stance wheel: beyond robust σ from the prediction (worst axis) its noise is inflated
        by (d / robust)², beyond the gate it is rejected; when every stance wheel is rejected for
        ``max_rejected_ticks`` the estimate is what is wrong: accept them all and widen the
        velocity covariance to re-lock; then the contact-height pseudo-measurement for the stance
        wheels whose velocity was believed, with the same weights) and the state.
        Returns ``(state or None, rejected measurements, finite)``."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, self._q_kin, self._v_kin)
        left, right = self._wheel_frames
        views = self._views
        if views is None:  # the wheel frames' placements and twists by Pinocchio's frame calls
            pose_left = pin.updateFramePlacement(model, data, left).homogeneous
            pose_right = pin.updateFramePlacement(model, data, right).homogeneous
            poses = (pose_left[:3, :3], pose_left[:3, 3], pose_right[:3, :3], pose_right[:3, 3])
            twists = (pin.getFrameVelocity(model, data, left, _LWA).vector,
                      pin.getFrameVelocity(model, data, right, _LWA).vector, False)  # fmt: skip
        else:  # frames at their joints' origins, joint axes: the joints' placements and twists (views)
            poses, twists = views[:4], views[7:10]
        pin.centerOfMass(model, data, pin.VELOCITY, False)
        # k_G: invariant to the base translation and to a common linear velocity, so the
        # kinematics relative to the base (q_kin, v_kin) give the world value
        if views is None:
            momentum = pin.computeCentroidalMomentum(model, data).angular
            com, vcom = data.com[0], data.vcom[0]
        else:
            pin.computeCentroidalMomentum(model, data)  # into data.hg, of which views[6] is a view
            com, vcom, momentum = views[4:7]
        out = np.empty(self._state_size)
        rv, g2, c2, flat, h2, settle_s, max_rejected = self._filter_parameters
        try:
            self._rejected_ticks, rejected, finite = self._correct(
                *poses, *twists, self._radius, self._meas, self._has_meas,
                self._dz, self._wheel_centres_rel, filter_step, self._x, self._accel, dt, q00, q01, q11,
                self._contact, rv, g2, c2, flat, self._contact_height, self._contact_prev,
                h2, settle_s, self._settle_left_s, max_rejected, self._rejected_ticks, self._scratch,
                self._rotation_rows, self._gyro, self._q_kin, self._v_kin, com, vcom, momentum, out,
            )  # fmt: skip
        except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
            from rollwalk.interrupts import reraise_interrupt

            reraise_interrupt(error)
        if not finite:
            return None, rejected, False
        nq, nv = model.nq, model.nv
        o = nq + nv
        state = RobotState(
            time_s=self._time_s,
            q=out[0:nq],
            v=out[nq:o],
            com_position_world=out[o : o + 3],
            com_velocity_world=out[o + 3 : o + 6],
            base_linear_velocity_world=out[o + 6 : o + 9],
            base_angular_velocity_world=out[o + 9 : o + 12],
            wheel_centre_position_world=out[o + 12 : o + 18].reshape(2, 3),
            wheel_contact=self._contact.copy(),
            centroidal_angular_momentum_world=out[o + 18 : o + 21],
        )
        self._state = state
        return state, rejected, True

    # ------------------------------------------------------------------ internals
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
            x, y, z, w = self._quat.tolist()  # zero acceleration: a specific force that cancels gravity
            r = rotation_rows_from_quaternion(x, y, z, w)
            acc = [-r[6] * GRAVITY_Z, -r[7] * GRAVITY_Z, -r[8] * GRAVITY_Z]
        qn = sum(c * c for c in quat) if len(quat) == 4 and all(map(isfinite, quat)) else 0.0
        if not 0.25 < qn < 4.0:
            bad.append("imu quaternion")
            quat = list(quaternion_after_rotation(*self._quat.tolist(), gyro[0], gyro[1], gyro[2], dt))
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

    def _views_of_data(self) -> tuple | None:
        """Views of the estimator's ``pin.Data`` that the tick reads instead of asking Pinocchio
        (eigenpy shares the memory, which each pass overwrites): each wheel joint's world
        rotation and position (the wheel frames sit at their joints' origins with their axes),
        the CoM and its velocity, the centroidal angular momentum. None when a wheel frame is
        elsewhere or the views do not follow the data (then the frame calls run)."""
        model, data = self._model, self._data
        frames = [model.frames[f] for f in self._wheel_frames]
        if not all(np.array_equal(f.placement.homogeneous, np.eye(4)) for f in frames):
            return None

        def fresh() -> tuple:
            (jl, left), (jr, right) = ((f.parentJoint, data.oMi[f.parentJoint]) for f in frames)
            return (
                left.rotation, left.translation, right.rotation, right.translation, data.com[0],
                data.vcom[0], data.hg.vector[3:6], data.v[jl].vector, data.v[jr].vector, True,
            )  # fmt: skip

        views = fresh()
        # after a pass at another configuration each must still equal what pin.Data gives
        q = pin.integrate(model, pin.neutral(model), np.linspace(0.1, 0.5, model.nv))
        pin.forwardKinematics(model, data, q, np.linspace(-1.0, 1.0, model.nv))
        pin.centerOfMass(model, data, pin.VELOCITY, False)
        pin.computeCentroidalMomentum(model, data)
        if not all(np.array_equal(a, b) for a, b in zip(views, fresh(), strict=True)):
            return None
        # and the compiled twists must be the frame calls' floats (rollwalk.rotations.
        # rotated_as_pinocchio assumes this build's summation order): compare at that state
        left, right = self._wheel_frames
        outputs = []
        for poses, twists in (
            (views[:4], views[7:10]),
            (views[:4], (pin.getFrameVelocity(model, data, left, _LWA).vector,
                         pin.getFrameVelocity(model, data, right, _LWA).vector, False)),
        ):  # fmt: skip
            meas, has_meas, dz, centres = (
                np.zeros((2, 3)),
                np.zeros(2, dtype=bool),
                np.zeros(2),
                np.zeros((2, 3)),
            )
            self._contact_measurements(*poses, *twists, self._radius, meas, has_meas, dz, centres)
            outputs.append(meas)
        return views if np.array_equal(*outputs) else None

    def _warm_up(self) -> None:
        """Compile the orientation step, or load it from the cache, now rather than in the first
        tick (on invalid readings: it returns at once, nothing is changed)."""
        nan = np.full(4, np.nan)
        joints = self._last_joint_position
        self._orientation_step(
            nan, nan[:3], nan[:3], joints, joints, 0.0, 0.0, True, 1.0, self._quat, self._gyro,
            self._last_joint_position, self._last_joint_velocity, self._q_kin, self._v_kin,
            self._revolute_q, self._revolute_sel, self._continuous, self._actuated_v, self._accel,
            self._rotation_rows,
        )  # fmt: skip

    def _kinematics(self, contact):  # noqa: ANN001, ANN202
        """Reset helper: the kinematics at the current estimate (orientation, last joint
        readings, gyro); returns (state, contact-point heights relative to the base)."""
        kernels_load = self._load_kinematics
        kernels_load(
            self._quat, self._gyro, self._last_joint_position, self._last_joint_velocity, self._q_kin,
            self._v_kin, self._revolute_q, self._revolute_sel, self._continuous, self._actuated_v,
        )  # fmt: skip
        x, y, z, w = self._quat.tolist()
        self._rotation_rows[:] = rotation_rows_from_quaternion(x, y, z, w)
        self._contact[:] = contact
        state, _, _ = self._correct_and_output(False, 0.0, 0.0, 0.0, 0.0)
        dz = [float(d) if has else 0.0 for d, has in zip(self._dz, self._has_meas, strict=True)]
        return state, dz
