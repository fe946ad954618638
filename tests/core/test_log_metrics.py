"""Metrics are computed from the log: check them on synthetic logs with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from rollwalk.log import TickLog
from rollwalk.metrics import compute_metrics, count_events, count_steps, rise_time


def _synthetic_log(n=3000, dt=0.001, v_star=1.0, tau_s=0.3):
    channels = {
        "time": 1,
        "com_velocity_true": 3,
        "com_velocity_est": 3,
        "com_position_true": 3,
        "com_position_est": 3,
        "base_velocity_true": 3,
        "base_velocity_est": 3,
        "base_position_true": 3,
        "base_rpy_true": 3,
        "command": 2,
        "phase": 1,
        "non_wheel_contact": 1,
        "obstacle_contact": 1,
        "qp_failure": 1,
        "tau": 12,
        "wbc_us": 1,
        "planner_us": 1,
        "estimator_us": 1,
        "sim_us": 1,
    }
    log = TickLog(n, channels)
    for name in log.names:
        log.channel(name)[:] = 0.0
    log.size = n
    t = np.arange(n) * dt
    log.channel("time")[:, 0] = t
    v = np.where(t > 0.5, v_star * (1 - np.exp(-(t - 0.5) / tau_s)), 0.0)
    log.channel("com_velocity_true")[:, 0] = v
    log.channel("com_velocity_est")[:, 0] = v + 0.01
    log.channel("command")[:, 0] = np.where(t >= 0.5, v_star, 0.0)
    log.channel("com_position_true")[:, 0] = np.cumsum(v) * dt
    log.channel("base_position_true")[:, 2] = 0.9 - 0.1 * (t > 2.0)
    log.channel("base_rpy_true")[:, 1] = 0.2 * np.sin(t)
    log.meta["effort_limit"] = np.full(12, 100.0)
    return log, t, v


def test_rise_time_matches_the_first_order_response():
    log, t, v = _synthetic_log()
    m = compute_metrics(log, steady_start_s=2.0, command_start_s=0.5)
    assert m["rise_time_s"] == pytest.approx(-0.3 * np.log(0.1), abs=2e-3)  # 90 % of a first-order step
    assert m["min_base_height"] == pytest.approx(0.8)
    assert m["max_tilt_rad"] == pytest.approx(0.2, abs=1e-6)  # max of 0.2 sin t on [0, 3 s]
    assert m["estimator_com_velocity_rmse"] == pytest.approx(0.01)
    expected_err = np.mean(np.abs(v[t >= 2.0] - 1.0))
    assert m["speed_error"] == pytest.approx(expected_err)


def test_rise_time_never_reached_is_nan():
    t = np.linspace(0, 1, 11)
    assert np.isnan(rise_time(t, np.zeros(11), 1.0, 0.0))


def test_steps_and_events_are_counted():
    phase = np.array([0, 0, 1, 1, 2, 2, 1, 0, 0])
    assert count_steps(phase) == 3
    assert count_events(np.array([0, 1, 1, 0, 1, 0])) == 2
    assert count_events(np.array([1, 0])) == 1


def test_log_round_trip(tmp_path):
    log, _, _ = _synthetic_log(n=10)
    path = log.save(tmp_path / "log.npz")
    back = TickLog.load(path)
    assert back.size == 10
    np.testing.assert_array_equal(back["com_velocity_true"], log["com_velocity_true"])
    np.testing.assert_array_equal(back.meta["effort_limit"], np.full(12, 100.0))


def _stepping_log(on_ground: np.ndarray, phase: np.ndarray, dt: float = 0.001) -> dict:
    n = len(phase)
    return {
        "time": (np.arange(n) * dt)[:, None],
        "com_velocity_true": np.zeros((n, 3)),
        "com_position_true": np.zeros((n, 3)),
        "phase": phase[:, None].astype(float),
        "mode": np.zeros((n, 1)),
        "wheel_ground_contact": on_ground.astype(float),
        "wheel_slip": np.zeros((n, 2)),
        "wheel_speed": np.zeros((n, 2)),
        "nonholonomic_residual": np.zeros((n, 1)),
        "qp_torque_ratio": np.zeros((n, 1)),
    }


def test_a_stance_wheel_landing_late_is_not_a_lift_but_leaving_the_ground_is():
    from rollwalk.metrics import PHASE_CODES
    from rollwalk.outputs import locomotion_figures
    from rollwalk.scenarios import get_scenario

    config = get_scenario("hybrid-walk").prepare(get_scenario("hybrid-walk").defaults())
    ls, rs = PHASE_CODES["LS"], PHASE_CODES["RS"]
    phase = np.array([0] * 100 + [ls] * 250 + [rs] * 250)
    ground = np.ones((600, 2), dtype=bool)
    ground[100:350, 1] = False  # LS: the right wheel swings
    ground[350:600, 0] = False  # RS: the left wheel swings
    ground[350:380, 1] = False  # ... and the right (its stance) lands 30 ms into it
    f = locomotion_figures(config, _stepping_log(ground, phase))
    assert not f["stance_wheel_lifted"] and f["max_stance_landing_s"] == pytest.approx(0.030)
    ground[450:480, 1] = False  # down, then 30 ms in the air: lifted
    assert locomotion_figures(config, _stepping_log(ground, phase))["stance_wheel_lifted"]
    ground[350:600, 1] = False  # never down in its single support: lifted throughout
    f = locomotion_figures(config, _stepping_log(ground, phase))
    assert f["stance_wheel_lifted"] and f["max_stance_landing_s"] == pytest.approx(0.250)


def test_channels_are_views_of_one_packed_row():
    log = TickLog(4, {"a": 1, "b": (2, 3), "c": 2})
    assert log.width == 9
    log.write_row([[1.5], np.arange(6.0), np.array([True, False])])  # bools are stored as 1.0 / 0.0
    assert log.size == 1
    np.testing.assert_array_equal(log["a"], [[1.5]])
    np.testing.assert_array_equal(log["b"], [np.arange(6.0).reshape(2, 3)])
    np.testing.assert_array_equal(log["c"], [[1.0, 0.0]])
    log.channel("b")[1, 1, 2] = 7.0  # writing a channel writes the packed row
    assert log._buffer[1, 6] == 7.0
    with pytest.raises(ValueError):  # a row of the wrong length is refused and not counted
        log.write_row([[1.0], np.zeros(6)])
    assert log.size == 1


def test_a_loaded_log_refuses_packed_rows(tmp_path):
    log, _, _ = _synthetic_log(n=5)
    back = TickLog.load(log.save(tmp_path / "log.npz"))
    with pytest.raises(ValueError, match="write_row"):
        back.write_row([np.zeros(back.width)])


def test_the_tick_writes_each_channel_in_its_place():
    """The loop's one packed write (TickLog.write_row) against what the tick computed."""
    from rollwalk.loop import ClosedLoop, log_channels
    from rollwalk.scenarios import get_scenario

    scenario = get_scenario("rolling")
    config = scenario.defaults()
    config.scenario, config.duration_s = "rolling", 0.02
    loop = ClosedLoop(config)
    try:
        log = loop.begin(TickLog(20, log_channels(loop.robot)))
        for _ in range(20):
            loop.tick(np.array([0.3, -0.1, 0.2]))
        row, state, refs, solution = log.size - 1, loop.state, loop.refs, loop.wbc.last_solution
        expected = {
            "time": [loop.time_s],
            "command": [0.3, -0.1, 0.2],
            "q_est": state.q,
            "v_est": state.v,
            "base_velocity_est": state.base_linear_velocity_world,
            "com_position_est": state.com_position_world,
            "com_velocity_est": state.com_velocity_world,
            "com_position_ref": refs.com_position_world,
            "com_velocity_ref": refs.com_velocity_world,
            "com_acceleration_ref": refs.com_acceleration_world,
            "zmp_ref": refs.zmp_position_world,
            "wheel_centre_ref": refs.wheel_centre_position_world,
            "wheel_ground_contact": loop.wheels_on_ground,
            "tau": loop.tau,
            "qp_torque_ratio": [solution.torque_ratio],
            "contact_force": solution.forces_world,
            "contact_moment": solution.moments,
            "nonholonomic_residual": [solution.nonholonomic_residual],
            "qp_failure": [solution.fallback],
            "estimator_us": [loop.timings_us[0]],
            "planner_us": [loop.timings_us[1]],
            "wbc_us": [loop.timings_us[2]],
            "sim_us": [loop.timings_us[3]],
            "external_wrench_est": solution.external_wrench_world,
        }
        for name, value in expected.items():
            expected_row = np.reshape(value, log[name].shape[1:])
            np.testing.assert_array_equal(log[name][row], expected_row, err_msg=name)
        np.testing.assert_array_equal(log["base_position_true"][row], log["q_true"][row, 0:3])
        for name in ("base_rpy_true", "com_position_true", "wheel_centre_true", "ground_height"):
            assert np.isnan(log[name]).all(), f"{name} is derived after the run"
        loop.derive_truth(log)
        assert np.isfinite(log["com_position_true"]).all() and np.isfinite(log["ground_height"]).all()
    finally:
        loop.close()
