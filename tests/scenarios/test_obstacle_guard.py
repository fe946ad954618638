"""Issue 13, items 4 and 5: the obstacle supervisors never drive into an obstacle they know.

``parts.SwingOverInterval`` (box, trench) times one hybrid episode at the speed the robot has
(the command held through it) or brakes before the obstacle; ``ShiftByGait`` and
``SidestepPastWall`` (barrier) brake when the shift cannot finish before the wall. The fast
tests run the supervisors on a point moving with their command (``parts.rehearse``); the
closed-loop ones are judged from the log.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rollwalk.errors import ConfigError
from rollwalk.loop import run_scenario
from rollwalk.scenarios import get_scenario, parts


def _config(name: str, **changes):
    scenario = get_scenario(name)
    config = scenario.defaults()
    for key, value in changes.items():
        section, field = key.split("__")
        setattr(getattr(config, section) if section != "config" else config, field, value)
    return scenario, config


def _rehearse(name: str, **changes):
    scenario, config = _config(name, **changes)
    far = {"hybrid-obstacle": "far_face", "hybrid-trench": "far_edge", "hybrid-barrier": "far_face"}[name]
    return parts.rehearse(config, scenario.supervisor(config), getattr(scenario, far)(config)), config


def test_the_swing_lengthens_at_the_apex_as_the_speed_falls():
    _, config = _config("hybrid-obstacle")
    sup = get_scenario("hybrid-obstacle").supervisor(config)
    T0 = config.planner.step_duration
    speeds = (20.0, 4.5, 3.5, 3.0, 2.5, 2.0)
    slow = [sup.swing_duration(v) for v in speeds]
    assert slow[0] == T0  # fast enough: the planner's step
    assert all(a <= b for a, b in zip(slow, slow[1:], strict=False)) and slow[-1] > slow[1] > T0
    # clear of the box for T_s − 2 t_up while travelling v·T_s: covers box + 2 (r + margin)
    for v, Ts in zip(speeds, slow, strict=True):
        if math.isfinite(Ts):
            assert v * (Ts - 2 * sup.t_up) >= 0.5 + 2 * sup.fixed_margin - 1e-9
    assert sup.swing_duration(1.0) == math.inf  # longer than hybrid.max_swing_duration


def test_the_stopping_distance_is_the_command_the_lag_and_the_lean():
    _, config = _config("hybrid-obstacle")
    h, p = config.hybrid, config.planner
    v = 4.5
    lean = 2 * h.brake_deceleration * p.com_height / p.gravity
    expected = v**2 / (2 * h.brake_deceleration) + v * h.brake_lag_s + lean + h.brake_margin
    assert parts.stopping_distance(config, v) == pytest.approx(expected)
    assert parts.stopping_distance(config, 0.0) == pytest.approx(lean + h.brake_margin)


def test_a_box_too_close_to_the_start_is_braked_for():
    r, config = _rehearse("hybrid-obstacle", obstacle__distance=1.5)
    assert r.stopped_s is not None and r.passed_s is None and r.episode_speed is None
    assert "braked" in r.abort_reason and "before the box" in r.abort_reason
    assert r.final_x + config.planner.wheel_radius < 1.5


def test_a_box_too_long_for_the_swing_is_braked_for_or_gone_around():
    r, config = _rehearse("hybrid-obstacle", obstacle__size_x=3.0, obstacle__method="over")
    assert r.stopped_s is not None and "longer than hybrid.max_swing_duration" in r.abort_reason
    assert r.final_x + config.planner.wheel_radius < config.obstacle.distance
    scenario, config = _config("hybrid-obstacle", obstacle__size_x=3.0)  # "auto"
    assert scenario.method(config) == "around"


@pytest.mark.parametrize("distance", [4.0, 6.0, 9.0, 15.0])
def test_a_box_before_v_star_is_stepped_over_at_the_speed_reached(distance):
    """At 5.5 m/s the ramp (2.5 m/s²) needs 6 m: a nearer box is passed at the held speed,
    and the ramp to v* resumes after the episode; the duration covers that return."""
    scenario, config = _config("hybrid-obstacle", command__speed=5.5, obstacle__distance=distance)
    r = parts.rehearse(config, scenario.supervisor(config), scenario.far_face(config))
    assert r.stopped_s is None and r.episode_speed is not None and r.passed_s is not None
    assert r.episode_speed <= 5.5 and (distance > 12 or r.episode_speed < 5.0)
    prepared = scenario.prepare(config)
    assert prepared.duration_s >= max(r.passed_s, r.speed_reached_s) + config.criteria.past_obstacle_s - 1e-9
    scenario.check(prepared)


def test_the_trench_supervisor_brakes_too():
    r, config = _rehearse("hybrid-trench", trench__distance=0.5)
    assert r.stopped_s is not None and "before the trench" in r.abort_reason
    assert r.final_x + config.planner.wheel_radius < 0.5


def test_the_barrier_supervisor_brakes_when_the_shift_cannot_finish():
    """The gait's supervisor: at the last tick a brake still stops before the wall, a shift that
    would end past the wall's face is not begun in earnest; a point does not move sideways, so
    at the default wall (5 m) it brakes too (in the simulators the robot shifts)."""
    for distance in (4.0, 5.0):
        r, config = _rehearse("hybrid-barrier", barrier__distance=distance)
        assert r.stopped_s is not None and "the gait had shifted" in r.abort_reason
        assert r.final_x + parts.base_half_length() < distance
    # the single-step variant brakes when one more episode no longer fits
    r, config = _rehearse("hybrid-barrier", barrier__method="single-steps", barrier__distance=4.0)
    assert r.stopped_s is not None and "the sidestep had shifted" in r.abort_reason
    assert r.final_x + parts.base_half_length() < 4.0


def test_the_abort_is_the_first_failure_reason():
    scenario, config = _config("hybrid-obstacle", obstacle__distance=1.5)
    config = scenario.prepare(config)
    m = {
        "fell": False,
        "fall_reason": "",
        "fall_time_s": None,
        "non_wheel_contacts": 0,
        "qp_failures": 0,
        "duration_s": config.duration_s,
        "error": None,
        "obstacle_contacts": 0,
        "steps": 0,
        "min_speed_after_reaching": None,
        "stance_wheel_lifted": False,
        "final_x": 1.2,
        "obstacle_abort_reason": "braked at t = 1.04 s, 1.26 m before the box at 1.17 m/s",
    }
    reasons = scenario.judge(m, config)
    assert reasons == ["stopped before the box: braked at t = 1.04 s, 1.26 m before the box at 1.17 m/s"]


def test_bad_guard_settings_are_one_config_error():
    scenario, config = _config("hybrid-obstacle")
    config.hybrid.brake_deceleration = 0.0
    with pytest.raises(ConfigError, match="hybrid.brake_deceleration"):
        scenario.prepare(config)
    config.hybrid.brake_deceleration, config.hybrid.swing_tracking = 1.5, 0.0
    with pytest.raises(ConfigError, match="hybrid.swing_tracking"):
        scenario.prepare(config)
    # no apex above the clearance height: the rise never clears (was an internal ValueError)
    config.hybrid.swing_tracking, config.hybrid.apex_extra = 0.65, 0.0
    with pytest.raises(ConfigError, match="hybrid.apex_extra"):
        scenario.prepare(config)


# ------------------------------------------------------------------------------ closed loop
@pytest.mark.slow
@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_a_box_it_cannot_clear_stops_the_robot_before_it(sim):
    """Box at 1.5 m, 4.5 m/s: no window fits before it; the robot brakes and stands still
    before the box (no fall, no contact), and the run fails with that reason."""
    scenario, config = _config("hybrid-obstacle", obstacle__distance=1.5, config__sim=sim)
    result = run_scenario(scenario, config)
    m, log = result.metrics, result.log
    assert not m["fell"] and m["obstacle_contacts"] == 0, m["failure_reasons"]
    assert m["failure_reasons"][0].startswith("stopped before the box: braked")
    assert m["steps"] == 0 and m["obstacle_gap_min"] > 0.0
    wheel_front = log["wheel_centre_true"][:, 0, 0] + config.planner.wheel_radius
    assert wheel_front.max() < 1.5
    assert abs(log["com_velocity_true"][-1, 0]) < 0.05  # at rest at the end
    assert not np.any(log["obstacle_contact"] > 0.5)


@pytest.mark.slow
def test_a_wall_the_shift_cannot_pass_stops_the_robot_before_it():
    """Wall at 3 m: the gait's shift cannot end before it; the supervisor returns to rolling
    and brakes in DS (PyBullet, both sides stop; MuJoCo, with the hybrid gait's 0.2 s steps,
    falls in the steps that wind the shift down, after it decided to brake: a known limit,
    docs/architecture.md, "Continuous hybrid stepping")."""
    scenario, config = _config(
        "hybrid-barrier", barrier__distance=3.0, config__duration_s=6.0, config__sim="pybullet"
    )
    result = run_scenario(scenario, config)
    m = result.metrics
    assert not m["fell"] and m["obstacle_contacts"] == 0, m["failure_reasons"]
    assert m["failure_reasons"][0].startswith("stopped before the barrier: braked")
    assert m["final_x"] < 3.0 and abs(result.log["com_velocity_true"][-1, 0]) < 0.05


def test_below_the_slowest_episode_speed_it_brakes():
    """hybrid.min_episode_speed (1.8 m/s): a trench at 1 m/s (a 0.54 s swing would fit; such
    episodes fell after the landing) is braked for, not stepped over."""
    r, config = _rehearse("hybrid-trench", command__speed=1.0, trench__distance=3.0)
    assert r.stopped_s is not None and "hybrid.min_episode_speed" in r.abort_reason
    assert r.final_x + config.planner.wheel_radius < 3.0
    ok, _ = _rehearse("hybrid-trench")  # the default, 2 m/s: stepped over
    assert ok.stopped_s is None and ok.episode_speed == pytest.approx(2.0, abs=0.05)


def test_a_box_too_slow_to_step_over_is_gone_around():
    """obstacle.method = "auto": over at 4.5 m/s; around below hybrid.min_episode_speed, by a
    shift away from the box's side that clears its inner edge by hybrid.wall_margin."""
    scenario, config = _config("hybrid-obstacle")
    assert scenario.method(config) == "over"
    config.command.speed = 1.5
    assert scenario.method(config) == "around"
    config.obstacle.method = "over"
    assert scenario.method(config) == "over"
    config.obstacle.method = "auto"
    from rollwalk.scenarios.hybrid_barrier import ShiftByGait

    assert isinstance(scenario.supervisor(config), ShiftByGait)
    h, p = config.hybrid, config.planner
    expected = 0.5 * p.clearance + 0.5 * 0.04 + h.wall_margin  # the box from the centre line
    assert scenario.around_shift(config) == pytest.approx(-expected)  # left box: to the right
    config.obstacle.side, config.obstacle.inner_edge_y = "right", 0.05
    assert scenario.around_shift(config) == pytest.approx(expected - 0.05)
    config.obstacle.method = "sideways"
    with pytest.raises(ConfigError, match="obstacle.method='sideways' is not allowed"):
        scenario.prepare(config)


@pytest.mark.slow
def test_a_slow_robot_goes_around_the_box():
    """1.5 m/s, box at 4 m on the right (MuJoCo): the hybrid gait shifts the robot left, the
    right wheel passes beside the box, no contact; judged from the log."""
    scenario, config = _config(
        "hybrid-obstacle", command__speed=1.5, obstacle__distance=4.0, obstacle__side="right"
    )
    result = run_scenario(scenario, config)
    m, log = result.metrics, result.log
    assert m["success"], m["failure_reasons"]
    assert m["obstacle_method"] == "around" and m["obstacle_contacts"] == 0 and m["steps"] > 0
    x, y = log["wheel_centre_true"][:, 1, 0], log["wheel_centre_true"][:, 1, 1]
    beside = (x > 4.0 - config.planner.wheel_radius) & (x < 4.5 + config.planner.wheel_radius)
    assert beside.any() and np.all(y[beside] > 0.02)  # the right wheel's path clears the box's edge (y = 0)
