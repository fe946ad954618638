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
