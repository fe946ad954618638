"""The state over the actuation delay (``rollwalk.estimation.prediction``): math against the
closed-form integral of constant accelerations, and in closed loop, judged from the log, a 16 ms
delay that the controller is told of."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rollwalk.estimation.prediction import DelayPredictor
from rollwalk.robot import RobotModel
from rollwalk.robot.state import state_from_qv

DT = 0.001  # [s]


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.default()


def test_constant_accelerations_integrate_in_closed_form(robot: RobotModel) -> None:
    """n ticks of a constant q̈ from (q0, v0) with the base not turning: v = v0 + n a dt and, for
    the semi-implicit Euler steps, p = p0 + n v0 dt + a dt² n (n + 1)/2 (the joints alike)."""
    n = 16
    predictor = DelayPredictor(robot, n, DT)
    q0 = robot.nominal_configuration()
    v0 = np.zeros(robot.nv)
    v0[0], v0[2] = 1.0, -0.1  # [m/s] base linear velocity, base frame (the base level: world too)
    leg = robot.actuated_idx_v[0]
    v0[leg] = 0.5  # [rad/s] a hip joint
    a = np.zeros(robot.nv)
    a[0], a[1], a[leg] = 2.0, -1.0, 3.0  # [m/s², rad/s²]
    for _ in range(n):
        predictor.record(a)
    q, v = predictor.integrate(q0, v0)
    np.testing.assert_allclose(v, v0 + n * a * DT, atol=1e-12)
    expected = v0 * n * DT + a * DT**2 * n * (n + 1) / 2
    np.testing.assert_allclose(pin.difference(robot.pin_model, q0, q), expected, atol=1e-12)


def test_the_predicted_state_is_derived_at_the_time_ahead(robot: RobotModel) -> None:
    predictor = DelayPredictor(robot, 4, DT)
    state = state_from_qv(robot, 1.0, robot.nominal_configuration(), np.zeros(robot.nv))
    assert DelayPredictor(robot, 0, DT).predict(state) is state  # no delay: the estimate itself
    a = np.zeros(robot.nv)
    a[0] = 1.0
    for qdd in (a, a, np.full(robot.nv, np.nan), a):  # a failed QP's q̈ counts as zero
        predictor.record(qdd)
    ahead = predictor.predict(state)
    assert ahead.time_s == pytest.approx(1.004)
    # a translation along the base's x (the nominal base is pitched a little): the CoM moves with it
    x_base = pin.Quaternion(state.q[3:7]).toRotationMatrix()[:, 0]
    np.testing.assert_allclose(ahead.com_velocity_world, 3 * DT * x_base, atol=1e-12)
    moved = ahead.com_position_world - state.com_position_world
    np.testing.assert_allclose(moved, DT**2 * (1 + 2 + 2 + 3) * x_base, atol=1e-12)
    np.testing.assert_array_equal(ahead.wheel_contact, state.wheel_contact)


@pytest.mark.slow
def test_a_known_16_ms_delay_is_compensated_in_closed_loop() -> None:
    """rolling at 1 m/s with the torques 16 ms late (MuJoCo, seed 0): told of the delay the
    controller tracks to a few mm/s; without the prediction it oscillates (0.23 m/s measured)."""
    from rollwalk.config import apply_overrides
    from rollwalk.runs import run_config
    from rollwalk.scenarios import get_scenario

    scenario = get_scenario("rolling")
    errors = {}
    for told in (0.0, 0.016):
        config = scenario.defaults()
        apply_overrides(config, ["timing.actuation_delay_s=0.016", f"timing.delay_compensation_s={told}"])
        metrics = run_config(scenario, config)
        assert not metrics["fell"]
        errors[told] = metrics["speed_error"]
    assert errors[0.016] < 0.01 < 0.1 < errors[0.0]  # [m/s]
