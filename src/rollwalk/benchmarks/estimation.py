"""Benchmark: one :meth:`StateEstimator.update` tick (target ≤ 50 µs at 1 kHz).

The readings are a rolling robot's: nominal posture with flexing knees, spinning wheels and
white noise on every sensor, both wheels in contact (the most expensive case), with one tick
in a hundred of single stance.
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin

from rollwalk.benchmarks import script_main, stats_s
from rollwalk.constants import GRAVITY
from rollwalk.estimation import EstimatorConfig, StateEstimator
from rollwalk.robot.model import RobotModel


class _Readings:
    """Duck-typed ``rollwalk.sim.backend.SensorReadings`` (the benchmark needs no simulator)."""

    __slots__ = (
        "time_s",
        "imu_quaternion_xyzw",
        "imu_gyro_base",
        "imu_accelerometer_base",
        "joint_position",
        "joint_velocity",
        "joint_torque",
    )

    def __init__(self, **kwargs: object) -> None:
        for k, v in kwargs.items():
            setattr(self, k, v)


def _readings(robot: RobotModel, n: int, dt: float, seed: int = 0) -> list[_Readings]:
    rng = np.random.default_rng(seed)
    q0 = robot.nominal_configuration()
    joints0 = robot.nominal_joint_positions()
    rot = pin.Quaternion(q0[3:7]).toRotationMatrix()
    wheels = list(robot.wheel_joint_indices)
    knees = [robot.joint_index("left_knee"), robot.joint_index("right_knee")]
    out = []
    for k in range(n):
        t = k * dt
        jp = joints0.copy()
        jv = np.zeros(robot.num_actuated)
        jp[knees] += 0.1 * np.sin(2 * np.pi * t)
        jv[knees] = 0.2 * np.pi * np.cos(2 * np.pi * t)
        jp[wheels] = 12.5 * t
        jv[wheels] = 12.5
        out.append(
            _Readings(
                time_s=t,
                imu_quaternion_xyzw=q0[3:7] + rng.normal(0, 1e-3, 4),
                imu_gyro_base=rng.normal(0, 0.01, 3),
                imu_accelerometer_base=rot.T @ np.array([0.0, 0.0, GRAVITY]) + rng.normal(0, 0.1, 3),
                joint_position=jp + rng.normal(0, 1e-3, robot.num_actuated),
                joint_velocity=jv + rng.normal(0, 0.05, robot.num_actuated),
                joint_torque=np.zeros(robot.num_actuated),
            )
        )
    return out


def run(quick: bool = False, robot: RobotModel | None = None) -> dict:
    """Median and p99 [µs] of one estimator tick over many ticks of ``robot`` (default: the shipped one)."""
    robot = robot if robot is not None else RobotModel.default()
    dt = 0.001
    n = 3_000 if quick else 30_000
    readings = _readings(robot, n, dt)
    est = StateEstimator(robot, EstimatorConfig())
    est.reset(robot.nominal_configuration())
    for s in readings[:200]:  # warm-up
        est.update(s, (True, True), dt)
    est.reset(robot.nominal_configuration())
    times = np.empty(n)
    clock = time.perf_counter
    for k, s in enumerate(readings):
        contact = (True, k % 100 != 0)
        t0 = clock()
        est.update(s, contact, dt)
        times[k] = clock() - t0
    return {"estimator_tick_us": stats_s(times)}


def main() -> None:
    script_main(run, __doc__.splitlines()[0])


if __name__ == "__main__":
    main()
