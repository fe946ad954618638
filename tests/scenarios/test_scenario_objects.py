"""The scenario objects and their registry: defaults, criteria and durations that follow the
command, runs too short to judge (an error before the run, a failure after it), and a scenario
registered from outside the package. No simulation except where a test says so."""

from __future__ import annotations

import copy
import math

import pytest

from rollwalk.errors import ConfigError, ScenarioError
from rollwalk.scenarios import SCENARIOS, Scenario, get_scenario, register
from rollwalk.scenarios.scenario import ScenarioConfig

BUILTIN = (
    "stand",
    "rolling",
    "rolling-terrain",
    "walking",
    "hybrid-obstacle",
    "hybrid-barrier",
    "hybrid-trench",
    "hybrid-walk",
    "steering",
)


def _prepared(name: str, **command) -> ScenarioConfig:
    scenario = get_scenario(name)
    config = scenario.defaults()
    for key, value in command.items():
        setattr(config.command, key, value)
    return scenario.prepare(config)


def _metrics(**changes) -> dict:
    """Metrics of a clean run (every generic figure a judge reads), then ``changes``."""
    m = {
        "fell": False,
        "fall_time_s": None,
        "fall_reason": "",
        "non_wheel_contacts": 0,
        "qp_failures": 0,
        "duration_s": 5.0,
        "error": None,
        "obstacle_contacts": 0,
        "steps": 1,
        "min_speed_after_reaching": 4.4,
        "stance_wheel_lifted": False,
        "final_x": 15.0,
        "rise_time_s": 0.8,
        "speed_error": 0.01,
        "mean_speed": 1.0,
    }
    m.update(changes)
    return m


def test_the_registry_names_every_builtin_scenario_once_in_list_order():
    assert tuple(SCENARIOS) == BUILTIN
    for name, scenario in SCENARIOS.items():
        assert isinstance(scenario, Scenario) and scenario.name == name and scenario.summary
        assert scenario.defaults().scenario == name
    with pytest.raises(ScenarioError, match="unknown scenario 'nope'; choose one of stand, rolling"):
        get_scenario("nope")
    with pytest.raises(ScenarioError, match="already registered"):
        register(type(get_scenario("stand"))())


def test_a_scenario_defined_outside_the_package_can_be_registered():
    class Parked(Scenario):
        name = "test-parked"
        summary = "stand still for a while"
        duration_s = 2.0

    try:
        register(Parked())
        assert get_scenario("test-parked").default_duration(Parked().defaults()) == 2.0
        with pytest.raises(ScenarioError):
            register(Parked())
        register(Parked(), replace=True)
        with pytest.raises(ScenarioError, match="Scenario instance"):
            register(Parked)  # the class, not an instance
    finally:
        SCENARIOS.pop("test-parked", None)


def test_prepare_copies_the_config_and_fills_the_default_duration():
    scenario = get_scenario("hybrid-obstacle")
    config = scenario.defaults()
    before = copy.deepcopy(config)
    config.seed = 4
    prepared = scenario.prepare(config)
    assert prepared is not config and config.duration_s is None and config.noise.seed == before.noise.seed
    # the rehearsed nominal run (parts.rehearse): the command held from 1 s before the switch
    # (4.33 m/s, the ramp's end) to the episode's end plus the DS recentring (1.2 s), back at
    # 4.5 m/s at 5.48 s, + 1 s
    assert prepared.duration_s == 6.5 and prepared.noise.seed == 4
    config.duration_s = 7.25  # a duration the user set is kept
    assert scenario.prepare(config).duration_s == 7.25


def test_closed_loop_does_not_change_the_callers_config():
    from rollwalk.loop import ClosedLoop

    config = get_scenario("stand").defaults()
    config.seed = 5
    before = copy.deepcopy(config)
    loop = ClosedLoop(config)
    try:
        assert config == before
        assert loop.config is not config and loop.config.noise.seed == 5 and loop.config.duration_s == 10.0
    finally:
        loop.close()


@pytest.mark.parametrize("name", ["hybrid-obstacle", "hybrid-trench", "hybrid-barrier"])
def test_the_default_duration_follows_the_speed_and_the_obstacle_distance(name):
    scenario = get_scenario(name)
    base = _prepared(name).duration_s
    # the shipped defaults: hybrid-obstacle's episode is rehearsed at the ramp's end (6.5 s)
    assert base == {"hybrid-obstacle": 6.5}.get(name, scenario.duration_s)
    slow = _prepared(name, speed=0.5 * scenario.defaults().command.speed)
    assert slow.duration_s > base
    # long enough to judge, and to reach the obstacle at the nominal command kinematics
    assert slow.duration_s >= scenario.required_duration(slow)[0]
    scenario.check(slow)
    further = scenario.defaults()
    section = {"hybrid-obstacle": "obstacle", "hybrid-trench": "trench", "hybrid-barrier": "barrier"}[name]
    getattr(further, section).distance += 20.0
    assert scenario.prepare(further).duration_s > base


def test_hybrid_obstacle_at_3_5_m_s_gets_a_duration_that_reaches_the_box():
    config = _prepared("hybrid-obstacle", speed=3.5)
    # ramp 1.4 s from 0.3 s covers 2.45 m; the rest of 12.5 m at 3.5 m/s takes 2.87 s: the box
    # is passed at 4.57 s, plus criteria.past_obstacle_s (1 s), rounded up to 0.5 s
    assert config.duration_s == 6.0
    assert config.duration_s > 0.3 + 1.4 + (12.5 - 2.45) / 3.5 + 1.0


def test_the_obstacle_min_speed_follows_the_command():
    scenario = get_scenario("hybrid-obstacle")
    fast = _prepared("hybrid-obstacle")
    assert scenario.min_speed(fast) == pytest.approx(4.0)  # 4.5 − 0.5: the former fixed 4.0
    slow = _prepared("hybrid-obstacle", speed=3.6)
    assert scenario.min_speed(slow) == pytest.approx(3.1)
    ok = _metrics(min_speed_after_reaching=3.4, duration_s=slow.duration_s)
    assert scenario.judge(ok, slow) == []  # 3.4 m/s at v* = 3.6 is fine (below the old 4.0)
    low = scenario.judge(_metrics(min_speed_after_reaching=3.0, duration_s=slow.duration_s), slow)
    assert len(low) == 1 and "3.00 m/s < 3.10 m/s" in low[0]
    fast_low = scenario.judge(_metrics(min_speed_after_reaching=3.9), fast)
    assert len(fast_low) == 1 and "< 4.00 m/s" in fast_low[0]


@pytest.mark.parametrize(
    ("name", "duration"),
    [
        ("hybrid-obstacle", 1.0),
        ("rolling", 0.6),
        ("hybrid-barrier", 3.0),
        ("hybrid-trench", 2.0),
        ("walking", 4.0),
    ],
)
def test_a_run_too_short_to_judge_is_an_error_before_and_a_failure_after(name, duration):
    scenario = get_scenario(name)
    config = scenario.defaults()
    config.duration_s = duration
    config = scenario.prepare(config)  # a valid configuration ...
    with pytest.raises(ConfigError, match="too short to judge"):
        scenario.check(config)  # ... that a judged run refuses
    # and a judge given such a run's figures (otherwise perfect) fails it, never passes it
    m = _metrics(duration_s=duration, steps=30, com_drift=0.0, max_wheel_rotation_rad=0.0)
    m.update(lateral_shift=-1.0, max_abs_yaw_rad=0.0, final_x=30.0, trench_drops=0, shift_duration_s=2.5)
    m.update(walk_mean_velocity=[0.0, 0.0], max_heading_error_rad=0.0, walk_mean_heading_error_rad=0.0)
    reasons = scenario.judge(m, config)
    assert any("too short to judge" in r for r in reasons), reasons
    m["duration_s"] = scenario.prepare(scenario.defaults()).duration_s
    assert scenario.judge(m, config) == []  # the same figures over the default duration pass


def test_a_steady_state_error_that_is_not_a_number_fails():
    scenario = get_scenario("rolling")
    config = _prepared("rolling")
    assert scenario.judge(_metrics(duration_s=8.0), config) == []
    assert scenario.judge(_metrics(duration_s=8.0, speed_error=math.nan), config)


def test_a_forward_scenario_without_forward_speed_is_a_config_error():
    with pytest.raises(ConfigError, match="must be > 0 to reach"):
        _prepared("hybrid-obstacle", speed=0.0)


@pytest.mark.parametrize(
    "args",
    [
        ("hybrid-obstacle", "--duration", "1"),
        ("rolling", "--duration", "0.6"),
        ("hybrid-barrier", "--duration", "3"),
    ],
)
def test_the_cli_refuses_a_run_too_short_to_judge_in_one_line(tmp_path, args, cli_in_process):
    out = cli_in_process("run", *args, "--out", str(tmp_path / "r"), "--quiet")
    assert out.returncode == 2, out.stdout + out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "too short to judge" in lines[0], out.stderr
    assert not (tmp_path / "r" / "metrics.json").exists()


def test_show_config_gives_the_duration_that_follows_the_speed(cli_in_process):
    import json

    out = cli_in_process("run", "hybrid-obstacle", "--speed", "3.6", "--show-config")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["duration_s"] == 5.5
    out = cli_in_process("run", "hybrid-obstacle", "--speed", "3.6", "--duration", "9", "--show-config")
    assert json.loads(out.stdout)["duration_s"] == 9.0


def test_the_wall_clearance_reads_the_pelvis_width_from_the_robot_model():
    from rollwalk.robot import RobotModel
    from rollwalk.scenarios import parts

    assert parts.base_half_width() == parts.base_half_width(RobotModel.default()) == 0.15  # 0.3 m box
    barrier = get_scenario("hybrid-barrier")
    config = _prepared("hybrid-barrier")
    assert barrier.required_shift(config) == -(0.25 + 0.15 + config.hybrid.wall_margin)  # wall on the left
    config.barrier.side = "right"
    assert barrier.required_shift(config) > 0


@pytest.mark.parametrize(
    ("key", "value", "fragment"),
    [
        ("hybrid.sidestep_step", math.nan, "hybrid.sidestep_step=nan: expected a finite number"),
        ("planner.lqr_q", (1.0, math.inf, 1.0, 1.0), "planner.lqr_q"),
        ("obstacle.side", "up", "obstacle.side='up' is not allowed; choose one of left, right"),
        ("sim", "gazebo", "unknown simulator 'gazebo'; choose one of mujoco, pybullet"),
        ("criteria.speed_margin", -0.1, "criteria.speed_margin"),
    ],
)
def test_validation_names_the_bad_key_in_one_config_error(key, value, fragment):
    scenario = get_scenario("hybrid-obstacle")
    config = scenario.defaults()
    section, _, name = key.rpartition(".")
    target = config if not section else getattr(config, section)
    object.__setattr__(target, name, value)  # as an in-place edit would (planner is frozen)
    with pytest.raises(ConfigError) as err:
        scenario.prepare(config)
    assert fragment in str(err.value)
