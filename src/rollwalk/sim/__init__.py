"""rollwalk.sim: physics simulators (MuJoCo, PyBullet) behind one protocol, and terrains.

Use :func:`make_backend` to build one by name; the backends import their simulator lazily.
"""

from __future__ import annotations

import math
import os
import sys
from typing import TYPE_CHECKING

import numpy as np

from rollwalk.constants import SIMULATORS
from rollwalk.errors import ConfigError, DependencyError
from rollwalk.sim.backend import (
    MAX_PHYSICS_DT,
    MIN_PHYSICS_DT,
    Contact,
    SensorNoise,
    SensorReadings,
    SimBackend,
    SimConfig,
)
from rollwalk.sim.terrain import Box, Heightfield, Terrain, Trench, perlin_heightfield

if TYPE_CHECKING:
    from rollwalk.robot.model import RobotModel

if sys.platform.startswith("linux") and "mujoco" not in sys.modules:
    # MuJoCo picks its OpenGL platform when it is imported: default to headless EGL so that
    # offscreen rendering (videos) works without a display. Set MUJOCO_GL yourself to override.
    os.environ.setdefault("MUJOCO_GL", "egl")

BACKEND_NAMES = SIMULATORS  # the backends make_backend builds


def make_backend(
    name: str, robot: RobotModel, terrain: Terrain | None = None, config: SimConfig | None = None
) -> SimBackend:
    """The simulator ``name`` ("mujoco" or "pybullet") running ``robot`` on ``terrain``.

    Raises :class:`~rollwalk.errors.ConfigError` for an unknown name and
    :class:`~rollwalk.errors.DependencyError` when the simulator is not installed.
    """
    terrain = Terrain.flat() if terrain is None else terrain
    config = SimConfig() if config is None else config
    key = str(name).strip().lower()
    if key == "mujoco":
        try:
            from rollwalk.sim.mujoco_backend import MujocoBackend
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise DependencyError(f"the MuJoCo backend needs `pip install mujoco` ({exc})") from exc
        return MujocoBackend(robot, terrain, config)
    if key == "pybullet":
        try:
            from rollwalk.sim.pybullet_backend import PybulletBackend
        except ImportError as exc:  # pragma: no cover
            raise DependencyError(f"the PyBullet backend needs `pip install pybullet` ({exc})") from exc
        return PybulletBackend(robot, terrain, config)
    raise ConfigError(f"unknown simulator {name!r}; allowed: {', '.join(BACKEND_NAMES)}")


# ---------------------------------------------------------------------- shared by the backends
class ConfigurationPacker:
    """Fast Pinocchio ``q`` from a base pose and joint angles (vectorised ``RobotModel.configuration``)."""

    def __init__(self, robot: RobotModel) -> None:
        self.nq = robot.nq
        revolute = [(k, j.idx_q) for k, j in enumerate(robot.joints) if j.nq == 1]
        continuous = [(k, j.idx_q) for k, j in enumerate(robot.joints) if j.nq == 2]
        self.revolute_k, self.revolute_q = (np.array(a, dtype=int) for a in zip(*revolute, strict=True))
        self.continuous_k, self.continuous_q = (np.array(a, dtype=int) for a in zip(*continuous, strict=True))

    def __call__(
        self, base_position_world: np.ndarray, base_quaternion_xyzw: np.ndarray, joint_positions: np.ndarray
    ) -> np.ndarray:
        q = np.empty(self.nq)
        q[0:3] = base_position_world
        q[3:7] = base_quaternion_xyzw
        q[3:7] /= np.linalg.norm(q[3:7])
        q[self.revolute_q] = joint_positions[self.revolute_k]
        angles = joint_positions[self.continuous_k]
        q[self.continuous_q] = np.cos(angles)
        q[self.continuous_q + 1] = np.sin(angles)
        return q


def motor_torques(
    command: np.ndarray, joint_velocity: np.ndarray, effort_limit: np.ndarray, velocity_limit: np.ndarray
) -> np.ndarray:
    """Torques (12,) [N m] the motors apply: ``command`` clamped at ``±effort_limit``, and zero
    where a joint at or beyond its ``velocity_limit`` [rad/s] would be driven faster still.

    (A crude torque-speed limit: a motor cannot push past its no-load speed. Braking torques
    always pass.)
    """
    tau = np.clip(command, -effort_limit, effort_limit)
    too_fast = (np.abs(joint_velocity) >= velocity_limit) & (tau * joint_velocity > 0.0)
    return np.where(too_fast, 0.0, tau)


def at_speed_limit(joint_velocity: np.ndarray, velocity_limit: np.ndarray) -> bool:
    """``(|joint_velocity| >= velocity_limit).any()`` (the test before :func:`motor_torques`), on
    Python floats: ~1 µs instead of ~2.3 µs of small NumPy calls, every physics step."""
    for w, limit in zip(joint_velocity.tolist(), velocity_limit.tolist(), strict=True):
        if abs(w) >= limit:
            return True
    return False


def _f64(x) -> np.ndarray:  # noqa: ANN001
    """``x`` as a C-ordered float array (itself when it is one)."""
    return np.ascontiguousarray(x, dtype=float)


def all_finite(x: np.ndarray) -> bool:
    """``np.isfinite(x).all()`` for a 1-D float array: ``x·x`` is finite only if every entry is
    (it overflows for entries > 1e154: then each is asked)."""
    return math.isfinite(x.dot(x)) or bool(np.isfinite(x).all())


class SensorNoiseModel:
    """White noise on the sensors, drawn from a generator seeded with ``SensorNoise.seed``.

    One tick's draws, in the order orientation (3), gyro (3), accelerometer (3), joint
    positions, joint velocities (each only when its σ > 0), come from a single
    ``rng.standard_normal`` call scaled per element: the same numbers as one
    ``rng.normal(0, σ)`` call per sensor group.
    """

    def __init__(self, noise: SensorNoise) -> None:
        self.noise = noise
        self.compiled = True  # False: always the Python branch of readings (the kernel's reference)
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.noise.seed)
        self._key: tuple | None = None
        self._noisy_readings = None

    def _layout(self, key: tuple) -> None:
        """Per-element σ of one tick's draws and where each group sits in them."""
        *sigmas, num_joints = key
        sizes = (3, 3, 3, num_joints, num_joints)
        scales: list[float] = []
        self._slices: list[slice | None] = []
        for sigma, size in zip(sigmas, sizes, strict=True):
            if sigma > 0:
                self._slices.append(slice(len(scales), len(scales) + size))
                scales += [float(sigma)] * size
            else:
                self._slices.append(None)
        self._scales = np.array(scales)
        # where each group sits in the readings' buffer (gyro, accelerometer, joints, torques)
        ends = np.cumsum((3, 3, num_joints, num_joints, num_joints)).tolist()
        self._fields = tuple(slice(a, b) for a, b in zip([0, *ends[:-1]], ends, strict=True))
        noisy = self._slices[1:]
        self._noisy_block = (
            slice(noisy[0].start, noisy[-1].stop) if all(where is not None for where in noisy) else None
        )
        # the compiled branch (sim.kernels.noisy_readings): the groups after the orientation
        # all noisy (one block) or none
        self._compiled = self.compiled and (self._noisy_block is not None or all(w is None for w in noisy))
        if self._noisy_readings is None:
            from rollwalk.sim.kernels import noisy_readings  # numba: imported with the first layout

            self._noisy_readings = noisy_readings
            x = np.zeros(3)  # compile, or load from the cache, now (not inside a timed tick)
            noisy_readings(0.0, 0.0, 0.0, 1.0, x, x, x, x, x, x, x, False, np.zeros(19))
        self._key = key

    def apply(self, clean: SensorReadings) -> SensorReadings:
        """The readings with noise added (the input is not modified)."""
        return self.readings(
            clean.time_s,
            clean.imu_quaternion_xyzw.tolist(),
            clean.imu_gyro_base,
            clean.imu_accelerometer_base,
            clean.joint_position,
            clean.joint_velocity,
            clean.joint_torque,
        )

    def readings(
        self,
        time_s: float,
        quaternion_xyzw,  # noqa: ANN001 - a sequence of 4 floats
        gyro_base: np.ndarray,
        accelerometer_base: np.ndarray,
        joint_position: np.ndarray,
        joint_velocity: np.ndarray,
        joint_torque: np.ndarray,
    ) -> SensorReadings:
        """:meth:`apply` from the clean values themselves (not modified; the array fields of the
        result are views of one new buffer, none shared with the input or another call),
        without building the clean readings first."""
        n = self.noise
        k = n.scale
        key = (
            n.orientation * k,
            n.gyro * k,
            n.accelerometer * k,
            n.joint_position * k,
            n.joint_velocity * k,
            joint_position.shape[0],
        )
        if key != self._key:
            self._layout(key)
        orientation, gyro, acc, position, velocity = self._slices
        scales = self._scales
        if self._compiled:  # every group after the orientation noisy, or none: one compiled call
            raw = self.rng.standard_normal(scales.size) if scales.size else scales
            n = joint_position.shape[0]
            out = np.empty(10 + 3 * n)
            ax, ay, az, aw = quaternion_xyzw
            try:
                self._noisy_readings(
                    float(ax), float(ay), float(az), float(aw), _f64(gyro_base), _f64(accelerometer_base),
                    _f64(joint_position), _f64(joint_velocity), _f64(joint_torque), raw, scales,
                    orientation is not None, out,
                )  # fmt: skip
            except SystemError as error:  # a Ctrl-C inside the kernel (rollwalk.interrupts)
                from rollwalk.interrupts import reraise_interrupt

                reraise_interrupt(error)
            return SensorReadings(
                time_s=time_s,
                imu_quaternion_xyzw=out[0:4],
                imu_gyro_base=out[4:7],
                imu_accelerometer_base=out[7:10],
                joint_position=out[10 : 10 + n],
                joint_velocity=out[10 + n : 10 + 2 * n],
                joint_torque=out[10 + 2 * n :],
            )
        draws = self.rng.standard_normal(scales.size) * scales if scales.size else None
        if orientation is None:
            quat = np.array(quaternion_xyzw, dtype=float)
        else:  # quat ⊗ exp(δ/2), δ [rad] a small rotation in the base frame (plain floats)
            d0, d1, d2 = draws[orientation].tolist()
            angle = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            k = math.sin(0.5 * angle) / angle if angle > 0 else 0.0
            bx, by, bz, bw = d0 * k, d1 * k, d2 * k, math.cos(0.5 * angle)
            ax, ay, az, aw = quaternion_xyzw
            x = aw * bx + ax * bw + ay * bz - az * by
            y = aw * by - ax * bz + ay * bw + az * bx
            z = aw * bz + ax * by - ay * bx + az * bw
            w = aw * bw - ax * bx - ay * by - az * bz
            norm = math.sqrt(x * x + y * y + z * z + w * w)
            quat = np.array((x / norm, y / norm, z / norm, w / norm))

        # the clean values in one fresh buffer (gyro, accelerometer, joint positions, velocities,
        # torques), the noise added in place (the same sums as x + draws), the fields views of it
        buffer = np.concatenate((gyro_base, accelerometer_base, joint_position, joint_velocity, joint_torque))
        if self._noisy_block is not None:  # every group after the orientation is noisy: one sum
            buffer[: self._noisy_block.stop - self._noisy_block.start] += draws[self._noisy_block]
        else:
            for where, field in zip((gyro, acc, position, velocity), self._fields[:4], strict=True):
                if where is not None:
                    buffer[field] += draws[where]
        gyro_field, acc_field, position_field, velocity_field, torque_field = self._fields
        return SensorReadings(
            time_s=time_s,
            imu_quaternion_xyzw=quat,
            imu_gyro_base=buffer[gyro_field],
            imu_accelerometer_base=buffer[acc_field],
            joint_position=buffer[position_field],
            joint_velocity=buffer[velocity_field],
            joint_torque=buffer[torque_field],
        )


__all__ = [
    "MAX_PHYSICS_DT",
    "MIN_PHYSICS_DT",
    "BACKEND_NAMES",
    "Box",
    "Contact",
    "Heightfield",
    "SensorNoise",
    "SensorReadings",
    "SimBackend",
    "SimConfig",
    "Terrain",
    "Trench",
    "make_backend",
    "perlin_heightfield",
]
