"""``walking``'s verdict, on synthetic metrics and a synthetic log: the mean CoM velocity over
the second half, per axis in the commanded heading frame, within 0.05 m/s of the command; the
heading; at least 20 steps; the wheels locked."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rollwalk.scenarios import get_scenario


def _metrics(**changes):
    m = {
        "fell": False,
        "fall_time_s": None,
        "fall_reason": "",
        "non_wheel_contacts": 0,
        "qp_failures": 0,
        "duration_s": 9.0,
        "error": None,
        "steps": 22,
        "walk_mean_velocity": [0.15, 0.0],
        "walk_mean_heading_error_rad": 0.0,
        "walk_path_drift": 0.4,  # a figure, not judged (a robot 0.04 m/s slow is 0.3 m behind)
        "max_heading_error_rad": 0.3,
        "max_wheel_rotation_rad": 0.1,
    }
    m.update(changes)
    return m


def _config(speed=0.15, lateral=0.0):
    scenario = get_scenario("walking")
    config = scenario.defaults()
    config.command.speed, config.command.lateral_speed = speed, lateral
    return scenario, scenario.prepare(config)


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({}, None),
        ({"walk_mean_velocity": [0.101, 0.049]}, None),
        ({"walk_mean_velocity": [0.099, 0.0]}, "forward"),
        ({"walk_mean_velocity": [0.15, -0.051]}, "lateral"),
        ({"walk_mean_velocity": [math.nan, math.nan]}, "forward"),
        ({"steps": 19}, "steps"),
        ({"max_heading_error_rad": 0.51}, "yawed"),
        ({"walk_mean_heading_error_rad": 0.11}, "mean heading"),
        ({"max_wheel_rotation_rad": 0.51}, "locked"),
    ],
)
def test_the_verdict(changes, reason):
    scenario, config = _config()
    reasons = scenario.judge(_metrics(**changes), config)
    if reason is None:
        assert reasons == []
    else:
        assert any(reason in r for r in reasons), reasons


def test_the_command_is_judged_on_each_axis():
    scenario, config = _config(0.1, 0.1)
    assert scenario.judge(_metrics(walk_mean_velocity=[0.1, 0.1]), config) == []
    assert scenario.judge(_metrics(walk_mean_velocity=[0.1, 0.0]), config)  # the lateral half missing
    assert scenario.judge(_metrics(walk_mean_velocity=[0.0, 0.1]), config)


class _Log(dict):
    def __init__(self, t, com, yaw, yaw_rate):
        n = t.size
        super().__init__(
            time=t[:, None],
            com_position_true=com,
            base_rpy_true=np.column_stack((np.zeros(n), np.zeros(n), yaw)),
            command=np.column_stack((np.zeros(n), np.zeros(n), np.full(n, yaw_rate))),
        )


def test_the_figure_is_the_second_half_in_the_heading_frame():
    """Turning at ω with the CoM moving at 0.1 m/s along the heading: the second half's mean
    velocity is (0.1, 0) in the heading frame; the first half (standing still) does not count;
    a heading that lags ψ* by 0.35 rad is a mean heading error of −0.35 rad."""
    scenario, config = _config(0.1, 0.0)
    config.duration_s = 8.0
    omega = 0.2  # [rad/s]
    t = np.arange(0.0, 8.0, 0.001)
    psi = omega * t
    s = np.where(t < 4.0, 0.0, 0.1 * (t - 4.0))  # arc length [m]
    # the path: x, y = ∫ 0.1 (cos ψ, sin ψ) dt from t = 4 s
    x = np.where(t < 4.0, 0.0, 0.1 / omega * (np.sin(psi) - math.sin(omega * 4.0)))
    y = np.where(t < 4.0, 0.0, 0.1 / omega * (math.cos(omega * 4.0) - np.cos(psi)))
    com = np.column_stack((x, y, np.full(t.size, 0.54)))
    assert s[-1] == pytest.approx(0.4, abs=1e-3)
    figures = scenario.figures(config, _Log(t, com, psi - 0.35, omega))
    vx, vy = figures["walk_mean_velocity"]
    assert vx == pytest.approx(0.1, abs=1e-3) and vy == pytest.approx(0.0, abs=1e-3)
    assert figures["walk_mean_heading_error_rad"] == pytest.approx(-0.35, abs=1e-6)
