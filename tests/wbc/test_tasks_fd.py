"""Every task's Jacobian and drift against finite differences (one generic harness).

For a task with quantity ``x(q)`` (or rotation ``R(q)``), along ``q(t) = q ⊕ (v t + ½ a t²)``,
``v(t) = v + a t``:

* ``J(q) v = d/dt x`` (velocity), checked where the task has a position;
* ``J(q) a + J̇ q̇ = d/dt [J(q(t)) v(t)]`` (acceleration, eq. 22).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from wbc_helpers import advance, random_state

from rollwalk.robot.model import RobotModel
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.constraints import NonholonomicConstraint
from rollwalk.wbc.tasks import (
    BaseOrientationTask,
    ComTask,
    PostureTask,
    WheelCamberTask,
    WheelCentreTask,
    WheelHeadingTask,
)

ROBOT = RobotModel.default()
H = 1e-5  # [s] finite-difference step


def _tasks():
    wheel_idx = ROBOT.wheel_joint_indices
    posture_joints = np.array([k for k in range(12) if k not in wheel_idx])
    return [
        ComTask(1.0, 1.0),
        BaseOrientationTask(1.0, 1.0),
        WheelCentreTask(0, 1.0, 1.0),
        WheelCentreTask(1, 1.0, 1.0),
        WheelCentreTask(0, 1.0, 1.0, num_axes=2),
        WheelHeadingTask(0, 1.0, 1.0),
        WheelHeadingTask(1, 1.0, 1.0),
        WheelCamberTask(0, 1.0, 1.0),
        WheelCamberTask(1, 1.0, 1.0),
        PostureTask(ROBOT, posture_joints, 1.0, 1.0),
        NonholonomicConstraint(0, "exact"),
        NonholonomicConstraint(1, "exact"),
    ]


def _config_at(q, v) -> Configuration:
    return Configuration.from_state(ROBOT, q, v)


def _task_velocity(task, config):
    return task.jacobian(config) @ config.v


@pytest.mark.parametrize("task", _tasks(), ids=lambda t: f"{type(t).__name__}-{getattr(t, 'name', '')}")
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobian_and_drift_match_finite_differences(task, seed):
    rng = np.random.default_rng(seed)
    q, v = random_state(ROBOT, rng)
    a = rng.normal(size=ROBOT.nv)
    config = _config_at(q, v)
    plus = _config_at(*advance(ROBOT, q, v, a, H))
    minus = _config_at(*advance(ROBOT, q, v, a, -H))

    # acceleration level: J a + drift = d/dt (J v)
    expected = (_task_velocity(task, plus) - _task_velocity(task, minus)) / (2 * H)
    actual = task.jacobian(config) @ a + task.drift(config)
    np.testing.assert_allclose(actual, expected, atol=2e-5 * (1 + np.abs(expected).max()))

    # velocity level: J v = d/dt x
    if hasattr(task, "position"):
        dx = (task.position(plus) - task.position(minus)) / (2 * H)
        np.testing.assert_allclose(_task_velocity(task, config), dx, atol=1e-6 * (1 + np.abs(dx).max()))
    elif hasattr(task, "rotation"):
        omega = pin.log3(task.rotation(plus) @ task.rotation(minus).T) / (2 * H)
        np.testing.assert_allclose(_task_velocity(task, config), omega, atol=1e-6 * (1 + np.abs(omega).max()))


@pytest.mark.parametrize("seed", [0, 1])
def test_contact_point_geometry(seed):
    """r_WC points down from W, has length r, is perpendicular to the wheel axis, and its rate
    matches finite differences."""
    rng = np.random.default_rng(seed)
    q, v = random_state(ROBOT, rng)
    a = rng.normal(size=ROBOT.nv)
    config = _config_at(q, v)
    for i in range(2):
        r_wc = config.contact_offset[i]
        assert np.isclose(np.linalg.norm(r_wc), ROBOT.wheel_radius)
        assert abs(r_wc @ config.wheel_axis[i]) < 1e-12
        assert r_wc[2] < 0.0
        plus = _config_at(*advance(ROBOT, q, v, a, H)).contact_offset[i]
        minus = _config_at(*advance(ROBOT, q, v, a, -H)).contact_offset[i]
        np.testing.assert_allclose(config.contact_offset_rate[i], (plus - minus) / (2 * H), atol=1e-7)


def test_com_drift_and_dynamics_terms():
    """M, h agree with RNEA: M a + h = rnea(q, v, a); M is symmetric."""
    rng = np.random.default_rng(3)
    q, v = random_state(ROBOT, rng)
    a = rng.normal(size=ROBOT.nv)
    config = _config_at(q, v)
    np.testing.assert_allclose(config.M, config.M.T)
    tau = pin.rnea(ROBOT.pin_model, ROBOT.pin_model.createData(), q, v, a)
    np.testing.assert_allclose(config.M @ a + config.h, tau, atol=1e-9)
