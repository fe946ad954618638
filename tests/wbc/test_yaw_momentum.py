"""The yaw-momentum task (``YawMomentumTask``): its row is the yaw row of the centroidal map
(a rigid yaw rotation has ``k_z = I_z ω``), and its target turns the robot back to the heading
(``k_z* = I_z k_ψ e_ψ``). Its Jacobian and drift are checked by finite differences with every
other task (tests/wbc/test_tasks_fd.py)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rollwalk.references import TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.tasks import YawMomentumTask

ROBOT = RobotModel.default()


def _level_nominal() -> np.ndarray:
    """The nominal posture with a level base (its z axis the world's)."""
    q = ROBOT.nominal_configuration()
    q[3:7] = (0.0, 0.0, 0.0, 1.0)
    return q


def _rows(task, q, v, refs):
    A, b = np.zeros((1, ROBOT.nv + 6)), np.zeros(1)
    task.rows(Configuration.from_state(ROBOT, q, v), refs, A, b)
    return A, b


def test_a_rigid_yaw_rotation_has_the_composite_yaw_inertia():
    q = _level_nominal()
    omega = 0.7  # [rad/s] about the world vertical
    v = np.zeros(ROBOT.nv)
    v[5] = omega
    data = ROBOT.pin_model.createData()
    pin.ccrba(ROBOT.pin_model, data, q, v)
    task = YawMomentumTask(ROBOT, damping=5.0)
    A, _ = _rows(task, q, v, TaskReferences())
    k_z = A[0, : ROBOT.nv] @ v * ROBOT.total_mass
    assert k_z == pytest.approx(data.Ig.inertia[2, 2] * omega, rel=1e-9)
    assert task.yaw_inertia == pytest.approx(data.Ig.inertia[2, 2], rel=1e-2)  # at the nominal pose


@pytest.mark.parametrize("error", [0.2, -0.1])
def test_at_rest_the_target_turns_the_robot_back(error):
    """At rest (k_z = 0, no drift) with the base yawed by −e from its target: the desired
    k̇_z / m is d·I_z·k_ψ·e / m, toward the target; without the heading gain it is 0."""
    q = _level_nominal()
    v = np.zeros(ROBOT.nv)
    refs = TaskReferences()
    refs.base_rotation_world = pin.utils.rpyToMatrix(0.0, 0.0, error)  # the target yaw: e
    d, k_psi = 5.0, 1.0
    task = YawMomentumTask(ROBOT, damping=d, heading_gain=k_psi)
    _, b = _rows(task, q, v, refs)
    assert b[0] == pytest.approx(d * task.yaw_inertia * k_psi * error / ROBOT.total_mass, rel=1e-9)
    _, b0 = _rows(YawMomentumTask(ROBOT, damping=d), q, v, refs)
    assert b0[0] == 0.0
