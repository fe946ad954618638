"""Every task's Jacobian and drift against finite differences (one generic harness).

The tasks are those of the controller's stack (every contact pattern, the stance wheels'
camber, and a task registered from outside the package; the paper's form of the rolling
constraint is not a derivative, tests/wbc/test_nonholonomic.py compares it), so a new task with
a Jacobian (``jacobian``/``drift``, and ``position`` or ``rotation``) is covered without an edit
here. For a task with quantity ``x(q)`` (or rotation ``R(q)``), along
``q(t) = q ⊕ (v t + ½ a t²)``, ``v(t) = v + a t``:

* ``J(q) v = d/dt x`` (velocity), checked where the task has a position;
* ``J(q) a + J̇ q̇ = d/dt [J(q(t)) v(t)]`` (acceleration, eq. 22).

The wheel heading (whose Jacobian depends on its reference ψ*) is checked at ψ* ≠ 0 as well.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from wbc_helpers import BaseHeightTask, advance, random_state

from rollwalk.references import TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.wbc import WBCConfig, WholeBodyController, register_task
from rollwalk.wbc.configuration import Configuration
from rollwalk.wbc.registry import unregister_task

ROBOT = RobotModel.default()
H = 1e-5  # [s] finite-difference step


def _stack_tasks():
    """The motion tasks of every stack a config can build, one per (class, name, wheel)."""
    register_task(BaseHeightTask)
    try:
        configs = [
            WBCConfig(
                camber_stance_wheels=True,
                levels={**WBCConfig().levels, "base_height": 1, "coaxial_wheels": 1},
            ),
        ]
        tasks = {}
        for config in configs:
            for task in WholeBodyController(ROBOT, config).stack:
                if hasattr(task, "jacobian") and hasattr(task, "drift"):
                    key = (type(task).__name__, task.label)
                    tasks.setdefault(key, task)
    finally:
        unregister_task(BaseHeightTask.name)
    return tasks


TASKS = _stack_tasks()


def test_the_harness_covers_the_stack():
    names = {name for name, _ in TASKS}
    assert {"ComTask", "BaseOrientationTask", "BaseYawTask", "PostureTask", "StanceWheelTask"} <= names
    assert {"SwingWheelTask", "PointFootTask", "WheelHeadingTask", "WheelCamberTask"} <= names
    assert {"WheelRimSpeedTask", "NonholonomicConstraint", "BaseHeightTask", "CoaxialWheelsTask"} <= names


def _config_at(q, v) -> Configuration:
    return Configuration.from_state(ROBOT, q, v)


def _check(jacobian, drift, position, rotation, q, v, a, rotation_axes=None) -> None:
    config = _config_at(q, v)
    plus = _config_at(*advance(ROBOT, q, v, a, H))
    minus = _config_at(*advance(ROBOT, q, v, a, -H))

    # acceleration level: J a + drift = d/dt (J v)
    expected = (jacobian(plus) @ plus.v - jacobian(minus) @ minus.v) / (2 * H)
    actual = jacobian(config) @ a + drift(config)
    np.testing.assert_allclose(actual, expected, atol=2e-5 * (1 + np.abs(expected).max()))

    # velocity level: J v = d/dt x
    velocity = jacobian(config) @ config.v
    if position is not None:
        dx = (position(plus) - position(minus)) / (2 * H)
        np.testing.assert_allclose(velocity, dx, atol=1e-6 * (1 + np.abs(dx).max()))
    elif rotation is not None:
        omega = pin.log3(rotation(plus) @ rotation(minus).T)[rotation_axes or slice(None)] / (2 * H)
        np.testing.assert_allclose(velocity, omega, atol=1e-6 * (1 + np.abs(omega).max()))


@pytest.mark.parametrize("key", list(TASKS), ids=lambda k: "-".join(filter(None, k)))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobian_and_drift_match_finite_differences(key, seed):
    task = TASKS[key]
    rng = np.random.default_rng(seed)
    q, v = random_state(ROBOT, rng)
    a = rng.normal(size=ROBOT.nv)
    position, rotation = getattr(task, "position", None), getattr(task, "rotation", None)
    _check(task.jacobian, task.drift, position, rotation, q, v, a, getattr(task, "rotation_axes", None))


@pytest.mark.parametrize("heading", [0.3, -2.0])
@pytest.mark.parametrize("wheel", [0, 1])
def test_the_heading_terms_at_a_heading_reference(heading, wheel):
    task = TASKS[("WheelHeadingTask", f"wheel_heading_{('left', 'right')[wheel]}")]
    refs = dataclasses.replace(TaskReferences(), wheel_heading_world=np.array([heading, heading]))
    rng = np.random.default_rng(wheel)
    q, v = random_state(ROBOT, rng)
    a = rng.normal(size=ROBOT.nv)
    _check(
        lambda c: task.terms(c, refs)[0][None, :],
        lambda c: np.array([task.terms(c, refs)[1]]),
        lambda c: np.array([task.terms(c, refs)[2]]),
        None,
        q,
        v,
        a,
    )
    # the task's value is the axle along the reference heading: 0 when the wheel rolls along ψ*
    config = _config_at(q, v)
    y = config.wheel_axis[wheel]
    assert task.terms(config, refs)[2] == pytest.approx(np.cos(heading) * y[0] + np.sin(heading) * y[1])


@pytest.mark.parametrize("rate", [0.7, -1.3])
@pytest.mark.parametrize("wheel", [0, 1])
def test_the_heading_terms_with_a_turning_target(rate, wheel):
    """Steering: ψ*(t) = ψ0 + ψ̇* t. The value e = f̂(ψ*)·ŷ(q): the task's rate (row·v plus its
    offset) is de/dt and row·a + drift is d²e/dt², both by central differences along the motion."""
    task = TASKS[("WheelHeadingTask", f"wheel_heading_{('left', 'right')[wheel]}")]
    rng = np.random.default_rng(10 + wheel)
    q, v = random_state(ROBOT, rng)
    a = rng.normal(size=ROBOT.nv)
    psi0 = 0.4

    def refs_at(t: float) -> TaskReferences:
        return dataclasses.replace(
            TaskReferences(),
            wheel_heading_world=np.full(2, psi0 + rate * t),
            wheel_heading_rate_world=np.full(2, rate),
        )

    def value(t: float) -> float:
        config = _config_at(*advance(ROBOT, q, v, a, t))
        return task.terms(config, refs_at(t))[2]

    config = _config_at(q, v)
    row, drift, e, offset = task._terms(config, refs_at(0.0))
    assert e == pytest.approx(value(0.0))
    h = 1e-4
    rate_fd = (value(h) - value(-h)) / (2 * h)
    accel_fd = (value(h) - 2 * e + value(-h)) / h**2
    assert row @ v + offset == pytest.approx(rate_fd, rel=1e-6, abs=1e-7)
    assert row @ a + drift == pytest.approx(accel_fd, rel=2e-3, abs=2e-3)


@pytest.mark.parametrize("seed", [0, 1])
def test_contact_point_geometry(seed):
    """r_WC points down from W, has length r, is perpendicular to the wheel axis, and its rate
    matches finite differences."""
    rng = np.random.default_rng(seed)
    q, v = random_state(ROBOT, rng)
    a = rng.normal(size=ROBOT.nv)
    config = _config_at(q, v)
    for i in range(ROBOT.num_wheels):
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


@pytest.mark.parametrize("seed", [0, 1])
def test_the_coaxial_offset_is_a_function_of_the_legs_alone(seed):
    """e = x̂_B·(p_0 − p_1) is a base-frame coordinate: moving the floating base (any velocity,
    any acceleration of its 6 coordinates) changes neither e nor ė, so the row's base columns
    vanish and e is the same after a rigid motion of the whole robot."""
    task = TASKS[("CoaxialWheelsTask", "coaxial_wheels")]
    rng = np.random.default_rng(20 + seed)
    q, v = random_state(ROBOT, rng)
    config = _config_at(q, v)
    np.testing.assert_allclose(task.jacobian(config)[0, :6], 0.0, atol=1e-12)
    moved = q.copy()
    moved[:3] += rng.normal(size=3)
    moved[3:7] = pin.Quaternion(pin.exp3(rng.normal(size=3)) @ pin.Quaternion(q[3:7]).matrix()).coeffs()
    np.testing.assert_allclose(task.position(_config_at(moved, v)), task.position(config), atol=1e-12)
