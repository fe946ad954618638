"""Lateral push recovery by stepping (rollwalk.planning.capture_step): the trigger on the LIPM
capture point, the timetable it installs, its end, and one closed-loop push judged from the log."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rollwalk.config import apply_overrides
from rollwalk.errors import ConfigError
from rollwalk.loop import run_scenario
from rollwalk.planning.capture_step import CaptureStepConfig, CaptureStepTrigger, landing_captures
from rollwalk.planning.gait import GaitStateMachine, PhaseInterval, Side, plan_hybrid_window
from rollwalk.references import ContactPhase, LocomotionMode
from rollwalk.robot.state import RobotState
from rollwalk.scenarios import get_scenario

Z_C, G, D = 0.54, 9.81, 0.22
OMEGA = math.sqrt(G / Z_C)


def _state(y: float, vy: float, yaw: float = 0.0, vx: float = 0.0) -> RobotState:
    """Wheels at ±D/2 about the origin, CoM at lateral offset y moving at (vx, vy), in the
    robot's frame, the whole picture turned by ``yaw`` about z."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    q = np.zeros(7 + 12)
    q[3:7] = (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))
    wheels = np.array([[0.0, D / 2, 0.08], [0.0, -D / 2, 0.08]]) @ rot.T
    return RobotState(
        time_s=0.0,
        q=q,
        v=np.zeros(6 + 12),
        com_position_world=rot @ np.array((0.0, y, Z_C)),
        com_velocity_world=rot @ np.array((vx, vy, 0.0)),
        base_linear_velocity_world=np.zeros(3),
        base_angular_velocity_world=np.zeros(3),
        wheel_centre_position_world=wheels,
        wheel_contact=np.ones(2, dtype=bool),
    )


def _trigger(**overrides: object) -> CaptureStepTrigger:
    return CaptureStepTrigger(CaptureStepConfig(**overrides), Z_C, G, D)


def test_capture_point_inside_the_support_does_not_step() -> None:
    # ξ = 0.2/ω = 0.047 m, the left wheel's line at 0.11 m less the 0.03 m inset: 0.08 m
    trigger, gait = _trigger(), GaitStateMachine()
    trigger.update(0.5, _state(0.0, 0.2), gait)
    assert gait.current.mode is LocomotionMode.ROLL and math.isinf(gait.current.end_s)
    assert trigger.triggers == 0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_capture_point_past_a_wheel_steps_on_that_wheel(sign: float) -> None:
    """ξ = 0.4/ω = 0.094 m > 0.08 m: single support at once on the wheel pushed toward, the
    steps short (capture_step.step_duration) with their own footstep-MPC T_s."""
    trigger, gait = _trigger(), GaitStateMachine()
    trigger.update(0.5, _state(0.0, 0.4 * sign), gait)
    cur = gait.current
    assert trigger.triggers == 1 and trigger.times_s == [0.5]
    assert cur.mode is LocomotionMode.HYBRID
    assert cur.phase is (ContactPhase.LS if sign > 0 else ContactPhase.RS)
    assert cur.start_s == 0.5 and cur.end_s == pytest.approx(0.7)
    assert cur.step_duration_s == pytest.approx(0.2) and cur.lift_height == pytest.approx(0.04)
    nxt = gait.status().next
    assert nxt.phase is (ContactPhase.RS if sign > 0 else ContactPhase.LS)


def test_the_decision_is_in_the_robots_frame() -> None:
    """The same push seen with the robot turned by 2 rad decides the same."""
    for yaw in (0.0, 2.0):
        trigger, gait = _trigger(), GaitStateMachine()
        xi, y_left, y_right = trigger.lateral_capture_point(_state(0.01, 0.4, yaw), 0.0)
        assert xi == pytest.approx(0.01 + 0.4 / OMEGA)
        assert (y_left, y_right) == pytest.approx((D / 2, -D / 2))
        trigger.update(0.5, _state(0.01, 0.4, yaw), gait)
        assert gait.current.phase is ContactPhase.LS


def test_the_turn_lean_is_no_push() -> None:
    """Turning left at ω = 0.5 rad/s at 3 m/s, the planner rides the CoM ω ẋ/ω₀² = 0.083 m
    inside (left of) the midline: taken out, it does not step."""
    lean = 0.5 * 3.0 / OMEGA**2
    trigger, gait = _trigger(), GaitStateMachine()
    trigger.update(0.5, _state(lean, 0.0, vx=3.0), gait, yaw_rate=0.5)
    assert trigger.triggers == 0
    trigger.update(0.5, _state(lean, 0.0, vx=3.0), gait, yaw_rate=0.0)  # unexplained: a push
    assert trigger.triggers == 1


def test_a_scheduled_timetable_is_left_alone_and_disabled_never_steps() -> None:
    gait = GaitStateMachine()
    window = plan_hybrid_window(0.0, 2.0, 3.0, 3.2, Side.LEFT, 0.3, 0.05, t_now=0.0)
    gait.schedule(window, 0.0)
    before = gait.current
    trigger = _trigger()
    trigger.update(0.01, _state(0.0, 0.6), gait)
    assert gait.current == before and trigger.triggers == 0
    off, gait = _trigger(enabled=False), GaitStateMachine()
    off.update(0.5, _state(0.0, 0.6), gait)
    assert gait.current.mode is LocomotionMode.ROLL and off.triggers == 0


def test_a_step_whose_touchdown_is_captured_is_the_last() -> None:
    """In left support with the CoM over the middle at rest, ξ at touchdown stays at the midline,
    inside the support a nominal step makes: the gait is told to roll after this step."""
    trigger, gait = _trigger(), GaitStateMachine()
    trigger.update(0.5, _state(0.0, 0.4), gait)  # LS from 0.5 to 0.7
    trigger.update(0.55, _state(0.05, 0.4), gait)  # first half: not decided yet
    assert gait.status().next.phase is ContactPhase.RS
    trigger.update(0.65, _state(0.0, 0.0), gait)  # second half, captured
    nxt = gait.status().next
    assert nxt.mode is LocomotionMode.ROLL and nxt.phase is ContactPhase.DS
    gait.update(0.71)
    trigger.update(0.71, _state(0.0, 0.0), gait)
    assert gait.current.mode is LocomotionMode.ROLL and trigger.steps == 1
    trigger.update(0.72, _state(0.0, 0.0), gait)  # rolling again: not re-triggered
    assert trigger.triggers == 1


@pytest.mark.parametrize(
    "key", ["capture_step.step_duration=0.01", "capture_step.max_steps=0", "capture_step.trigger_inset=-1"]
)
def test_bad_config_is_a_config_error(key: str) -> None:
    config = get_scenario("stand").defaults()
    apply_overrides(config, [key])
    with pytest.raises(ConfigError, match=key.split("=")[0]):
        get_scenario("stand").prepare(config).validate()


def _pushed_stand(enabled: bool, dv: float = 0.38):
    scenario = get_scenario("stand")
    config = scenario.defaults()
    apply_overrides(
        config,
        [
            "sim=pybullet",
            "duration_s=2.6",
            "push.time_s=0.5",
            f"push.delta_v=0,{dv},0",
            f"capture_step.enabled={str(enabled).lower()}",
        ],
    )
    return run_scenario(scenario, config)


def test_a_lateral_push_past_the_wheels_triggers_a_capture_step() -> None:
    """PyBullet, standing, Δv_y = 0.38 m/s for 0.1 s: without stepping the robot falls (the
    capture point leaves the wheels; at 1.92 s); with the trigger, judged from the log, the gait
    enters single support after the push began and the recovery is counted. The recovery does
    not hold: the robot falls at 1.87 s, after the step. Before PyBullet's link-friction fix (its
    wheels had μ/2) the double support held only 0.30 m/s and stepping saved 0.33; now the double
    support holds 0.36, where stepping makes it fall (2.00 s), and 0.38 falls either way
    (docs/robustness.md, "Lateral push recovery"). What the step does is tested in the LIPM
    (below); that it saves the robot in closed loop is not, because it does not."""
    without = _pushed_stand(False)
    assert without.metrics["fell"]
    result = _pushed_stand(True)
    m, log = result.metrics, result.log
    t, phase = log["time"].ravel(), log["phase"].ravel()
    single = t[phase != phase[0]]
    assert single.size and 0.5 <= single[0] <= 1.0  # stepped after the push began
    assert m["capture_step_recoveries"] >= 1 and m["capture_step_steps"] >= 1


def test_a_phase_with_its_own_step_duration_gets_a_footstep_mpc_for_it() -> None:
    """The footstep MPC of a capture step plans the following steps with the step's own T_s
    (eq. 10-11 depend on T_s): one QP per duration, built once; other phases use the planner's."""
    from rollwalk.planning import MotionPlanner, PlannerConfig
    from rollwalk.planning.gait import PhaseInterval

    planner = MotionPlanner(PlannerConfig())
    planner._interval = PhaseInterval(LocomotionMode.HYBRID, ContactPhase.LS, 0.0, 0.2, step_duration_s=0.2)
    qp = planner._footstep_qp_y()
    assert qp.step_duration == pytest.approx(0.2) and qp is planner._footstep_qp_y()
    assert (qp.d_min, qp.d_max, qp.clearance) == (
        planner.walking.qp_y.d_min,
        planner.walking.qp_y.d_max,
        planner.walking.qp_y.clearance,
    )
    planner._interval = PhaseInterval(LocomotionMode.HYBRID, ContactPhase.LS, 0.0, 0.3)
    assert planner._footstep_qp_y() is planner.walking.qp_y


def _lipm_push_recovery(dv: float, first: str, step_s: float, delay_s: float = 0.0) -> tuple[float, float]:
    """Point-foot LIPM and the footstep MPC (the module docstring's figures): a lateral push of
    ``dv`` [m/s] over 0.1 s with the DS ZMP at its limit (the wheel line less 0.02 m), ``delay_s``
    more DS, then 8 steps of ``step_s`` from stance ``first`` ("L" the pushed-toward wheel), each
    landing the MPC's first foothold, re-solved every 1 ms. Returns the final (y, ẏ)."""
    from rollwalk.planning.footsteps import FootstepQP

    qp = FootstepQP(
        com_height=Z_C,
        step_duration=step_s,
        horizon=3,
        clearance=D,
        d_min=0.12,
        d_max=0.40,
        weight_velocity=1.0,
        weight_step=1.0,
    )
    dt, y, v = 1e-3, 0.0, 0.0
    feet = {"L": D / 2, "R": -D / 2}
    for k in range(int(round((0.1 + delay_s) / dt))):
        zmp = min(max(y + v / OMEGA, feet["R"] + 0.02), feet["L"] - 0.02)
        v += (OMEGA**2 * (y - zmp) + (dv / 0.1 if k < 100 else 0.0)) * dt
        y += v * dt
    stance = first
    for _ in range(8):
        side, y_st = (1 if stance == "L" else -1), feet[stance]
        for k in range(int(round(step_s / dt))):
            footholds = qp.solve((y, v), y_st, step_s - k * dt, side, 0.0)
            v += OMEGA**2 * (y - y_st) * dt
            y += v * dt
        stance = "R" if stance == "L" else "L"
        feet[stance] = float(footholds[0])
    return y, v


def test_lipm_capture_steps_on_the_pushed_side_catch_what_the_far_side_cannot() -> None:
    """The module docstring's LIPM figures: 0.2 s steps from the pushed-side wheel, triggered at
    once, catch 0.55 m/s (the CoM ends nearly at rest) and not 0.6; from the far wheel 0.1 s
    later, 0.5 m/s diverges."""
    _, v = _lipm_push_recovery(0.55, "L", 0.2)
    assert abs(v) < 0.3
    y, v = _lipm_push_recovery(0.6, "L", 0.2)
    assert abs(v) > 1.0 or abs(y) > 3.0
    y, v = _lipm_push_recovery(0.5, "R", 0.2, delay_s=0.1)
    assert abs(v) > 1.0 or abs(y) > 3.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_landing_captures_predicts_the_capture_point_at_touchdown_by_eq_9(sign: float) -> None:
    """Left stance at y = +D/2, 0.1 s left: ξ₁ − y_st = (ξ − y_st) e^{ω·0.1}. A nominal-width
    landing (D to the right) holds ξ₁ when it is ≥ inset inside both wheel lines."""

    phase = ContactPhase.LS if sign > 0 else ContactPhase.RS
    step = PhaseInterval(LocomotionMode.HYBRID, phase, 0.0, 0.2)
    growth = math.exp(OMEGA * 0.1)

    def captures(margin_td: float) -> bool:
        # the state whose predicted touchdown ξ₁ lies margin_td inside the stance wheel's line
        xi = sign * (D / 2 - margin_td / growth)  # ξ − y_st = −sign·margin_td / growth
        return landing_captures(_state(xi, 0.0), step, 0.1, OMEGA, D, 0.03)

    assert captures(0.05) and captures(0.031) and captures(D - 0.031)
    assert not captures(0.029) and not captures(-0.02) and not captures(D - 0.029)
