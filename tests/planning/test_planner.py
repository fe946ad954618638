"""MotionPlanner: smoke tests per mode and closed loops with an ideal tracker (fake RobotState)."""

import math

import numpy as np
import pytest

from rollwalk.benchmarks.planning import R_WHEEL, IdealRobot
from rollwalk.errors import ConfigError
from rollwalk.planning import (
    ContactPhase,
    GaitEvent,
    GaitStateMachine,
    LocomotionMode,
    MotionPlanner,
    PlannerConfig,
)


def run(planner, gait, robot, command, duration, dt=0.002, events=(), log=None):
    events = sorted(events)
    steps = int(round(duration / dt))
    refs = None
    for _ in range(steps):
        while events and robot.t >= events[0][0] - 1e-9:
            gait.process_event(events.pop(0)[1], robot.t)
        status = gait.update(robot.t)
        refs = planner.update(robot.state(), command, status)
        if log is not None:
            log.append(refs)
        robot.track(refs, dt)
    return refs


def check_references_are_sane(refs):
    for name in (
        "com_position_world",
        "com_velocity_world",
        "com_acceleration_world",
        "wheel_centre_position_world",
        "wheel_centre_velocity_world",
        "wheel_centre_acceleration_world",
    ):
        assert np.all(np.isfinite(getattr(refs, name))), name
    np.testing.assert_allclose(refs.base_rotation_world, np.eye(3))
    assert refs.com_position_world[2] == pytest.approx(0.54, abs=1e-4)


@pytest.mark.parametrize("use_mpc", [False, True])
def test_rolling_reaches_commanded_speed(use_mpc):
    planner = MotionPlanner(PlannerConfig(use_mpc=use_mpc))
    gait, robot, log = GaitStateMachine(), IdealRobot(), []
    refs = run(planner, gait, robot, (1.0, 0.0), 3.0, log=log)
    check_references_are_sane(refs)
    assert refs.mode is LocomotionMode.ROLL and refs.phase is ContactPhase.DS and not refs.wheels_locked
    assert robot.vcom[0] == pytest.approx(1.0, abs=0.01)
    speeds = np.array([r.com_velocity_world[0] for r in log])
    rise = np.argmax(speeds >= 0.9) * 0.002
    assert 0.0 < rise < 2.0
    # wheels under the CoM, side by side, nominal width, on the ground
    np.testing.assert_allclose(refs.wheel_centre_position_world[:, 0], robot.com[0], atol=0.01)
    np.testing.assert_allclose(refs.wheel_centre_position_world[:, 1], [0.11, -0.11], atol=1e-9)
    np.testing.assert_allclose(refs.wheel_centre_position_world[:, 2], R_WHEEL)
    assert refs.com_position_world[1] == pytest.approx(0.0, abs=1e-9)
    wheel_acc = np.array([r.wheel_centre_acceleration_world[0, 0] for r in log])
    assert np.max(np.abs(wheel_acc)) <= planner.config.wheel_acceleration_max + 1e-9
    assert planner.mpc_failures == 0


def test_hybrid_steps_while_rolling_and_returns_to_rolling():
    cfg = PlannerConfig()
    planner = MotionPlanner(cfg)
    gait = GaitStateMachine(cfg.step_duration, cfg.weight_shift_duration)
    robot, log = IdealRobot(), []
    run(
        planner,
        gait,
        robot,
        (1.0, 0.0),
        5.0,
        events=[(2.0, GaitEvent.HYBRID), (4.0, GaitEvent.ROLL)],
        log=log,
    )
    phases = [r.phase for r in log]
    assert ContactPhase.LS in phases and ContactPhase.RS in phases
    assert log[-1].mode is LocomotionMode.ROLL
    ss = [r for r in log if r.phase is not ContactPhase.DS]
    for r in ss:
        check_references_are_sane(r)
        assert r.mode is LocomotionMode.HYBRID and not r.wheels_locked
        stance = 0 if r.phase is ContactPhase.LS else 1
        assert r.wheel_centre_position_world[stance, 2] == pytest.approx(R_WHEEL, abs=1e-4)
        assert r.footholds_y_world.shape == (cfg.footstep_horizon,)
    # every swing reaches the apex; the forward speed is kept while stepping
    runs = {}
    for r in ss:
        swing_row = 1 if r.phase is ContactPhase.LS else 0
        key = (r.phase, round(r.time_s + r.phase_time_left_s, 6))  # (phase, its end time)
        runs[key] = max(runs.get(key, 0.0), r.wheel_centre_position_world[swing_row, 2])
    assert len(runs) >= 5
    np.testing.assert_allclose(list(runs.values()), R_WHEEL + cfg.lift_height, atol=2e-3)
    assert all(abs(r.com_velocity_world[0] - 1.0) < 0.05 for r in ss)
    # the lateral motion stays bounded and the wheels keep apart
    assert max(abs(r.com_position_world[1]) for r in log) < 0.2
    gaps = [r.wheel_centre_position_world[0, 1] - r.wheel_centre_position_world[1, 1] for r in log]
    assert min(gaps) >= cfg.d_min - 1e-6
    assert robot.vcom[1] == pytest.approx(0.0, abs=0.05)  # settled after stepping


def test_hybrid_lateral_command_moves_sideways():
    cfg = PlannerConfig()
    planner = MotionPlanner(cfg)
    gait = GaitStateMachine(cfg.step_duration, cfg.weight_shift_duration)
    robot = IdealRobot()
    run(planner, gait, robot, (1.0, 0.2), 4.0, events=[(0.5, GaitEvent.HYBRID)])
    y0 = robot.com[1]
    run(planner, gait, robot, (1.0, 0.2), 1.2)
    assert (robot.com[1] - y0) / 1.2 == pytest.approx(0.2, abs=0.05)


def test_walking_in_place_keeps_the_com_near_the_start():
    cfg = PlannerConfig()
    planner = MotionPlanner(cfg)
    gait = GaitStateMachine(cfg.step_duration, cfg.weight_shift_duration)
    robot, log = IdealRobot(), []
    run(
        planner,
        gait,
        robot,
        (0.0, 0.0),
        0.3 + 20 * cfg.step_duration + 0.1,
        events=[(0.0, GaitEvent.WALK)],
        log=log,
    )
    assert gait.status().step_index >= 20
    assert all(r.wheels_locked for r in log)
    assert all(r.mode is LocomotionMode.WALK for r in log)
    assert max(np.hypot(r.com_position_world[0], r.com_position_world[1]) for r in log) < 0.2
    for r in log:
        check_references_are_sane(r)


def test_bad_command_and_config():
    planner = MotionPlanner()
    gait = GaitStateMachine()
    robot = IdealRobot()
    with pytest.raises(ValueError):
        planner.update(robot.state(), (math.nan, 0.0), gait.update(0.0))
    with pytest.raises(ValueError):
        planner.update(robot.state(), (100.0, 0.0), gait.update(0.0))
    with pytest.raises(ConfigError):
        PlannerConfig(step_duration=-1.0)
    with pytest.raises(ConfigError):
        PlannerConfig(d_min=0.5, d_max=0.2)


def test_config_from_robot_model():
    from rollwalk.robot.model import RobotModel

    cfg = PlannerConfig.from_robot_model(RobotModel.default(), use_mpc=True)
    assert cfg.use_mpc and cfg.wheel_radius == pytest.approx(0.08)
    assert 0.4 < cfg.com_height < 0.7 and cfg.clearance == pytest.approx(0.22, abs=0.02)
    with pytest.raises(ConfigError):
        PlannerConfig.from_robot_model(RobotModel.default(), no_such_option=1)


def test_heights_follow_the_ground_under_the_stance_wheels():
    planner = MotionPlanner(PlannerConfig())
    gait = GaitStateMachine()
    robot = IdealRobot()
    robot.wheels[:, 2] += 0.05  # on a 5 cm plateau
    robot.com[2] += 0.05
    refs = run(planner, gait, robot, (0.5, 0.0), 1.0)
    assert refs.com_position_world[2] == pytest.approx(0.59, abs=1e-6)
    np.testing.assert_allclose(refs.wheel_centre_position_world[:, 2], R_WHEEL + 0.05, atol=1e-6)
    flat = MotionPlanner(PlannerConfig(follow_ground_height=False))
    refs = run(flat, GaitStateMachine(), robot, (0.5, 0.0), 0.1)
    assert refs.com_position_world[2] == pytest.approx(0.54)


def test_hybrid_obstacle_window_at_speed_lifts_the_blocked_wheel_over_the_box():
    from rollwalk.planning import Side, plan_hybrid_window
    from rollwalk.planning.swing import obstacle_margin

    cfg = PlannerConfig(step_duration=0.35)
    planner = MotionPlanner(cfg)
    gait = GaitStateMachine(cfg.step_duration, cfg.weight_shift_duration)
    robot = IdealRobot()
    v, box = 4.5, (5.0, 5.5, 0.08)
    robot.vcom[0] = v
    lift, rise = 0.12, 0.3
    margin = obstacle_margin(v, cfg.step_duration, lift, rise, box[2], R_WHEEL, clearance=0.01)
    window = plan_hybrid_window(  # only the blocked wheel lifts: a full first step, longer shift
        robot.wheels[0, 0],
        v,
        box[0],
        box[1],
        Side.LEFT,
        cfg.step_duration,
        margin,
        t_now=0.0,
        weight_shift_duration=0.8,
        lift_height=lift,
        rise_fraction=rise,
    )
    gait.schedule(window, 0.0)
    log = []
    run(planner, gait, robot, (v, 0.0), 2.0, dt=0.001, log=log)
    over = [r for r in log if box[0] - R_WHEEL <= r.wheel_centre_position_world[0, 0] <= box[1] + R_WHEEL]
    assert over
    assert min(r.wheel_centre_position_world[0, 2] - R_WHEEL for r in over) >= box[2] + 0.01 - 1e-3
    assert all(r.wheel_centre_position_world[1, 2] == pytest.approx(R_WHEEL, abs=1e-4) for r in log)
    assert min(r.com_velocity_world[0] for r in log) > 4.4
    assert log[-1].mode is LocomotionMode.ROLL


class PDRobot(IdealRobot):
    """Keeps its own state: acceleration = reference feed-forward + PD on the reference error
    (a stand-in for the WBC), so that estimate noise is not injected into the true state."""

    kp, kd = 100.0, 20.0

    def __init__(self):
        super().__init__()
        self.vwheels = np.zeros((2, 3))

    def track(self, refs, dt):
        a = (
            refs.com_acceleration_world
            + self.kp * (refs.com_position_world - self.com)
            + self.kd * (refs.com_velocity_world - self.vcom)
        )
        aw = refs.wheel_centre_acceleration_world + self.kp * (refs.wheel_centre_position_world - self.wheels)
        aw += self.kd * (refs.wheel_centre_velocity_world - self.vwheels)
        self.com = self.com + self.vcom * dt + 0.5 * a * dt**2
        self.vcom = self.vcom + a * dt
        self.wheels = self.wheels + self.vwheels * dt + 0.5 * aw * dt**2
        self.vwheels = self.vwheels + aw * dt
        self.t += dt


@pytest.mark.parametrize("use_mpc", [False, True])
def test_noisy_estimates_give_finite_bounded_references(use_mpc):
    rng = np.random.default_rng(3)
    cfg = PlannerConfig(use_mpc=use_mpc)
    planner = MotionPlanner(cfg)
    gait = GaitStateMachine(cfg.step_duration, cfg.weight_shift_duration)
    robot = PDRobot()
    speeds = []
    for k in range(3000):
        if k == 500:
            gait.process_event(GaitEvent.HYBRID, robot.t)
        status = gait.update(robot.t)
        state = robot.state()
        state.com_position_world += rng.normal(0, 0.003, 3)
        state.com_velocity_world += rng.normal(0, 0.03, 3)
        state.wheel_centre_position_world += rng.normal(0, 0.002, (2, 3))
        refs = planner.update(state, (1.5, 0.0), status)
        for name in ("com_position_world", "wheel_centre_position_world", "wheel_centre_acceleration_world"):
            assert np.all(np.isfinite(getattr(refs, name)))
        assert np.all(np.abs(refs.wheel_centre_acceleration_world[:, 0]) <= cfg.wheel_acceleration_max + 1e-6)
        robot.track(refs, 0.002)
        speeds.append(robot.vcom[0])
    assert np.mean(speeds[-500:]) == pytest.approx(1.5, abs=0.05)
    assert abs(robot.com[1]) < 0.3
    assert gait.status().step_index > 10


@pytest.mark.parametrize("obstacle", [False, True])
def test_double_support_zmp_stays_between_the_wheels(obstacle):
    """The DS references before (weight shift) and after stepping (capture-point settle)."""
    from rollwalk.planning import Side, plan_hybrid_window

    cfg = PlannerConfig(step_duration=0.35)
    planner = MotionPlanner(cfg)
    gait = GaitStateMachine.from_config(cfg)
    robot = IdealRobot()
    if obstacle:
        robot.vcom[0] = v = 4.5
        gait.schedule(plan_hybrid_window(0.0, 4.5, 6.0, 6.5, Side.RIGHT, 0.35, 0.3), 0.0)
        events = []
    else:
        v = 1.0
        events = [(0.0, GaitEvent.HYBRID), (2.0, GaitEvent.ROLL)]
    log = []
    run(planner, gait, robot, (v, 0.0), 4.0, dt=0.001, log=log, events=events)
    ds = [r for r in log if r.phase is ContactPhase.DS]
    assert any(r.mode is LocomotionMode.HYBRID for r in ds) and any(r.mode is LocomotionMode.ROLL for r in ds)
    assert any(r.phase is not ContactPhase.DS for r in log)
    for r in ds:
        y_left, y_right = r.wheel_centre_position_world[:, 1]
        assert y_right + 0.015 <= r.zmp_position_world[1] <= y_left - 0.015
    mid = 0.5 * (log[-1].wheel_centre_position_world[0, 1] + log[-1].wheel_centre_position_world[1, 1])
    assert log[-1].com_position_world[1] == pytest.approx(mid, abs=1e-3)  # recentred
    assert abs(log[-1].com_velocity_world[1]) < 1e-2


def test_alip_stepping_state_is_the_velocity_the_angular_momentum_implies():
    """``stepping_model="alip"`` plans single support from ẏ − k_x/(m H): a CoM velocity that
    is all centroidal angular momentum (k_x = m H ẏ) plans like a CoM at rest, and with no
    momentum the two models are the same."""
    import dataclasses

    lipm_cfg = PlannerConfig()
    alip_cfg = dataclasses.replace(lipm_cfg, stepping_model="alip")
    lipm, alip = MotionPlanner(lipm_cfg), MotionPlanner(alip_cfg)
    lipm_moving = MotionPlanner(lipm_cfg)  # a twin of ``lipm``, for the last tick
    gait = GaitStateMachine(lipm_cfg.step_duration, lipm_cfg.weight_shift_duration)
    robot = IdealRobot()
    dt = 0.002
    gait.process_event(GaitEvent.HYBRID, 0.0)
    while gait.update(robot.t).phase is ContactPhase.DS or robot.t < 0.6:
        status = gait.update(robot.t)
        state = robot.state()
        refs = lipm.update(state, (1.0, 0.0), status)
        np.testing.assert_array_equal(
            alip.update(state, (1.0, 0.0), status).footholds_y_world, refs.footholds_y_world
        )
        robot.track(refs, dt)
    status = gait.update(robot.t)
    assert status.phase is not ContactPhase.DS
    at_rest = robot.state()
    moving = dataclasses.replace(at_rest, com_velocity_world=at_rest.com_velocity_world + (0.0, 0.2, 0.0))
    height = at_rest.com_position_world[2]  # the ideal robot's ground is at z = 0
    moving.centroidal_angular_momentum_world = np.array((alip_cfg.mass * height * 0.2, 0.0, 0.0))
    planned_alip = alip.update(moving, (1.0, 0.0), status).footholds_y_world
    planned_rest = lipm.update(at_rest, (1.0, 0.0), status).footholds_y_world
    # to 1e-5 m: the planner's H is above its low-passed ground estimate, not exactly z = 0
    np.testing.assert_allclose(planned_alip, planned_rest, atol=1e-5)
    planned_lipm = lipm_moving.update(moving, (1.0, 0.0), status).footholds_y_world  # the paper's model
    assert np.abs(planned_lipm - planned_rest).max() > 1e-2  # does see the CoM velocity


def test_stepping_model_is_validated():
    with pytest.raises(ConfigError, match="stepping_model"):
        PlannerConfig(stepping_model="cassie")
