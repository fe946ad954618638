"""``hybrid-walk``: continuous hybrid stepping (LS/RS while rolling, no DS between steps).

The whole default run (32 steps) passes in both simulators on noise seeds 0–2
(docs/architecture.md, "Continuous hybrid stepping"); seed 0 is tested here. The verdict's own
logic is tested on synthetic metrics.
"""

from __future__ import annotations

import numpy as np
import pytest

from rollwalk.errors import ConfigError
from rollwalk.loop import run_scenario
from rollwalk.metrics import PHASE_CODES
from rollwalk.scenarios import get_scenario
from rollwalk.scenarios.hybrid_walk import TRANSIENT_S, stepping_start_s


@pytest.mark.slow
@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_the_continuous_hybrid_gait_in_both_simulators(sim):
    """The default run (10 s, 32 steps), judged by its own criteria, and the contact sequence."""
    scenario = get_scenario("hybrid-walk")
    config = scenario.defaults()
    config.sim = sim
    result = run_scenario(scenario, config)
    m, log = result.metrics, result.log
    assert m["success"], m["failure_reasons"]
    phase = log["phase"][: log.size, 0]
    t = log["time"][: log.size, 0]
    stepping = t >= stepping_start_s(config) + config.planner.weight_shift_duration + 0.01
    # continuous: after the weight shift no double support at all, and the phases alternate
    assert not np.any(phase[stepping] == PHASE_CODES["DS"])
    switches = np.flatnonzero(np.diff(phase[stepping]) != 0)
    assert len(switches) >= config.criteria.min_steps - 1
    durations = np.diff(t[stepping][switches])
    np.testing.assert_allclose(durations, config.planner.step_duration, atol=2 * config.timing.control_dt)
    # the stance wheel rolls: the robot keeps v* while stepping
    assert m["hybrid_mean_forward_speed"] == pytest.approx(config.command.speed, abs=0.1)


@pytest.mark.slow
def test_a_lateral_command_is_tracked_by_the_stride_integral():
    """0.15 m/s sideways at 1 m/s (MuJoCo): within 0.05 m/s of the command with the integral on
    the command's scale (0.164 m/s measured, seed 0); without it the gait went 0.213 m/s (the
    footstep MPC's over-tracking, docs/architecture.md)."""
    scenario = get_scenario("hybrid-walk")
    config = scenario.defaults()
    config.command.lateral_speed = 0.15
    assert config.planner.hybrid_lateral_integral_gain == 0.3
    result = run_scenario(scenario, config)
    m = result.metrics
    assert m["success"], m["failure_reasons"]
    assert m["hybrid_mean_lateral_speed"] == pytest.approx(0.15, abs=0.05)


def _metrics(**changes):
    m = {
        "fell": False,
        "fall_time_s": None,
        "fall_reason": "",
        "non_wheel_contacts": 0,
        "qp_failures": 0,
        "duration_s": 10.0,
        "error": None,
        "steps": 32,
        "hybrid_window_s": 7.0,
        "hybrid_mean_forward_speed": 1.0,
        "hybrid_mean_lateral_speed": 0.0,
        "hybrid_min_wheel_gap_y": 0.15,
        "max_abs_yaw_rad": 0.1,
        "max_heading_error_rad": 0.1,  # |yaw − ψ*| (ψ* = 0 without a yaw-rate command)
    }
    m.update(changes)
    return m


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({}, None),
        ({"steps": 15}, "steps"),
        ({"hybrid_mean_forward_speed": 0.89}, "forward speed"),
        ({"hybrid_mean_lateral_speed": 0.051}, "lateral speed"),
        ({"hybrid_mean_lateral_speed": float("nan")}, "lateral speed"),
        ({"max_heading_error_rad": 0.16}, "yawed"),
        ({"hybrid_min_wheel_gap_y": 0.039}, "crossed"),
        ({"hybrid_window_s": 0.0}, "window"),
    ],
)
def test_the_verdict(changes, reason):
    scenario = get_scenario("hybrid-walk")
    config = scenario.prepare(scenario.defaults())
    reasons = scenario.judge(_metrics(**changes), config)
    if reason is None:
        assert reasons == []
    else:
        assert any(reason in r for r in reasons), reasons


def test_a_lateral_command_is_judged_against_itself():
    """Within max(0.05 m/s, 25 % of |v_y*|): 0.075 m/s at 0.3 m/s."""
    scenario = get_scenario("hybrid-walk")
    config = scenario.defaults()
    config.command.lateral_speed = 0.3
    config = scenario.prepare(config)
    assert scenario.judge(_metrics(hybrid_mean_lateral_speed=0.3), config) == []
    assert scenario.judge(_metrics(hybrid_mean_lateral_speed=0.37), config) == []
    assert scenario.judge(_metrics(hybrid_mean_lateral_speed=0.38), config)
    assert scenario.judge(_metrics(hybrid_mean_lateral_speed=0.0), config)


def test_the_forward_tolerance_follows_the_command():
    scenario = get_scenario("hybrid-walk")
    config = scenario.defaults()
    config.command.speed = 2.0
    config = scenario.prepare(config)
    assert scenario.judge(_metrics(hybrid_mean_forward_speed=1.81), config) == []
    assert scenario.judge(_metrics(hybrid_mean_forward_speed=1.79), config)


def test_too_short_to_step_is_refused():
    scenario = get_scenario("hybrid-walk")
    config = scenario.defaults()
    config.duration_s = stepping_start_s(config) + TRANSIENT_S
    with pytest.raises(ConfigError, match="too short"):
        scenario.check(scenario.prepare(config))
