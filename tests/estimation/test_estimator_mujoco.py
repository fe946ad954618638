"""The estimator on a MuJoCo simulation: real contact dynamics, the backend's sensors and noise.

A small ground-truth balance controller (wheel torque from the CoM-over-axle offset, leg joints
on PD) rolls the robot from rest to 0.8 m/s on flat ground; the estimator only sees the readings.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rollwalk.estimation import EstimatorConfig, StateEstimator
from rollwalk.robot.model import RobotModel

DT = 0.001  # [s]


def _simulate(robot: RobotModel, noisy: bool, duration: float = 2.0) -> dict[str, np.ndarray]:
    sim_pkg = pytest.importorskip("rollwalk.sim")
    pytest.importorskip("mujoco")
    noise = (
        sim_pkg.SensorNoise(
            gyro=0.01, accelerometer=0.1, orientation=0.005, joint_position=1e-3, joint_velocity=0.05
        )
        if noisy
        else sim_pkg.SensorNoise()
    )
    sim = sim_pkg.make_backend("mujoco", robot, config=sim_pkg.SimConfig(physics_dt=DT, noise=noise))
    q0 = robot.nominal_configuration()
    sim.reset(q0)
    est = StateEstimator(robot, EstimatorConfig())
    est.reset(q0)
    model, data = robot.pin_model, robot.pin_model.createData()
    posture = robot.nominal_joint_positions()
    wheels = list(robot.wheel_joint_indices)
    legs = [k for k in range(robot.num_actuated) if k not in wheels]
    rows: dict[str, list] = {k: [] for k in ("v_true", "v_est", "p_true", "p_est", "vcom_true", "vcom_est")}
    try:
        for k in range(int(duration / DT)):
            q, v = sim.ground_truth()
            com = pin.centerOfMass(model, data, q, v)
            vcom = data.vcom[0].copy()
            pin.updateFramePlacements(model, data)
            axle_x = 0.5 * sum(data.oMf[f].translation[0] for f in robot.wheel_frame_ids)
            joints = robot.joint_positions(q)
            tau = np.zeros(robot.num_actuated)
            tau[legs] = 300.0 * (posture[legs] - joints[legs]) - 10.0 * v[6:][legs]
            wheel_speed = robot.wheel_radius * float(np.mean(v[6:][wheels]))
            target = min(0.8 * k * DT, 0.8)
            u = 400.0 * (com[0] - axle_x) + 60.0 * (vcom[0] - wheel_speed) + 25.0 * (vcom[0] - target)
            tau[wheels] = 0.5 * u
            sim.set_torques(tau)
            sim.step()
            state = est.update(sim.read_sensors(), (True, True), DT)
            q, v = sim.ground_truth()
            com = pin.centerOfMass(model, data, q, v)
            rows["v_true"].append(pin.Quaternion(q[3:7]).toRotationMatrix() @ v[0:3])
            rows["v_est"].append(state.base_linear_velocity_world)
            rows["p_true"].append(q[0:3])
            rows["p_est"].append(state.base_position_world.copy())
            rows["vcom_true"].append(data.vcom[0].copy())
            rows["vcom_est"].append(state.com_velocity_world)
    finally:
        sim.close()
    return {k: np.array(v) for k, v in rows.items()}


@pytest.mark.parametrize("noisy", [False, True])
def test_estimator_on_mujoco_rolling(robot: RobotModel, noisy: bool) -> None:
    log = _simulate(robot, noisy)
    assert log["v_true"][-1, 0] > 0.6  # it rolled (and did not fall)
    ev = log["v_est"] - log["v_true"]
    velocity_rms = float(np.sqrt((ev**2).sum(axis=1).mean()))
    com_velocity_rms = float(np.sqrt(((log["vcom_est"] - log["vcom_true"]) ** 2).sum(axis=1).mean()))
    position_error = np.abs(log["p_est"] - log["p_true"]).max(axis=0)
    if noisy:
        assert velocity_rms < 0.04  # measured 0.015
        assert com_velocity_rms < 0.04  # measured 0.016
        assert position_error.max() < 0.01  # measured 1 mm
    else:
        assert velocity_rms < 0.005  # measured 2.6e-4 (MuJoCo's soft contact creeps a little)
        assert com_velocity_rms < 0.005
        assert position_error.max() < 0.005  # measured 0.15 mm
