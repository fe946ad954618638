"""The named scenarios (DESIGN.md section 7) with their pass criteria, computed from metrics."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from rollwalk.errors import ScenarioError
from rollwalk.scenarios.scenario import Scenario, ScenarioConfig

Metrics = dict[str, Any]


def _no_fall(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = []
    if m["fell"]:
        reasons.append(f"fell at t = {m['fall_time_s']:.2f} s ({m['fall_reason']})")
    if m["non_wheel_contacts"]:
        reasons.append(f"{m['non_wheel_contacts']} non-wheel contact(s) with the ground")
    ticks = max(1, round(m["duration_s"] / c.timing.control_dt))
    if m["qp_failures"] > c.criteria.max_qp_failure_fraction * ticks:
        reasons.append(
            f"the WBC fell back on {m['qp_failures']} of {ticks} ticks "
            f"(> {c.criteria.max_qp_failure_fraction:.0%})"
        )
    if m.get("error"):
        reasons.append(f"the run stopped on an error: {m['error']}")
    return reasons


# ---------------------------------------------------------------------------------------- stand
def _stand_defaults() -> ScenarioConfig:
    return ScenarioConfig(scenario="stand", duration_s=10.0)


def _stand_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    if m["com_drift"] > c.criteria.max_com_drift:
        reasons.append(f"CoM drifted {m['com_drift']:.3f} m > {c.criteria.max_com_drift} m")
    return reasons


# -------------------------------------------------------------------------------------- rolling
def _rolling_defaults() -> ScenarioConfig:
    c = ScenarioConfig(scenario="rolling", duration_s=8.0)
    c.command.speed = 1.0
    c.command.start_s = 0.5
    # The paper's Fig. 7 is a step; here the command rises at 2 m/s^2 (1 m/s in 0.5 s). With a
    # true step the LQR saturates the wheel acceleration and PyBullet's wheels slip at
    # f_x/f_z ≈ 0.5 (MuJoCo holds); `--set command.ramp_acceleration=0` gives the step.
    c.command.ramp_acceleration = 2.0
    return c


def _rolling_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    rise = m["rise_time_s"]
    if not math.isfinite(rise) or rise > c.criteria.max_rise_time_s:
        reasons.append(
            f"rise time to {c.criteria.rise_fraction:.0%} of v* = {rise:.2f} s > "
            f"{c.criteria.max_rise_time_s} s"
        )
    if m["speed_error"] > c.criteria.max_speed_error:
        reasons.append(
            f"steady-state mean |speed error| {m['speed_error']:.3f} m/s > {c.criteria.max_speed_error} m/s"
        )
    return reasons


def _rolling_terrain_defaults() -> ScenarioConfig:
    c = _rolling_defaults()
    c.scenario = "rolling-terrain"
    c.duration_s = 10.0
    c.terrain.kind = "perlin"
    c.terrain.max_height = 0.08
    c.criteria.min_mean_speed_fraction = 0.9
    c.criteria.steady_after_s = 2.0
    return c


def _rolling_terrain_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    need = c.criteria.min_mean_speed_fraction * c.command.speed
    if m["mean_speed"] < need:
        reasons.append(f"mean speed {m['mean_speed']:.3f} m/s < {need:.3f} m/s")
    return reasons


# ------------------------------------------------------------------------------ stepping common
def _stepping_planner(c: ScenarioConfig) -> None:
    """Single support for the shipped robot (heavy lower legs): T_s = 0.4 s, and the swing
    aims 1 cm below the contact height so that the wheel is down before the phase ends (the
    swing-wheel tracking lags by a few mm; a wheel still in the air when the WBC starts to
    count on it makes the robot hop)."""
    c.planner = replace(c.planner, step_duration=0.4, touchdown_depth=0.01)


# -------------------------------------------------------------------------------------- walking
def _walking_defaults() -> ScenarioConfig:
    """Walking in place on point feet. Its gains and weights were found by a random search
    over 21 planner and WBC settings, scored on noise seeds in both simulators
    (docs/architecture.md, "Walking"); what they say: steps of 0.365 s, a soft base-orientation
    task (weight 0.3 against the CoM's 7.8: the base absorbs the heavy swing leg's reaction
    instead of dragging the swing wheel) and low CoM-feedback gains (26 1/s², 3.35 1/s: a
    point foot corrects the CoM only through foot placement)."""
    c = ScenarioConfig(scenario="walking", duration_s=9.0, supervisor="walk")
    c.planner = replace(
        c.planner,
        step_duration=0.365,
        lift_height=0.044,
        clearance=0.245,
        d_min=0.08,
        touchdown_depth=0.007,
        swing_retarget_cutoff=0.265,
        swing_rise_fraction=0.395,
    )
    c.wbc = replace(
        c.wbc,
        com_kp=(26.0, 26.0, 200.0),
        com_kd=(3.35, 3.35, 28.0),
        swing_wheel_kp=530.0,
        swing_wheel_kd=46.0,
        base_kp=(112.0, 112.0, 100.0),
        base_kd=(21.2, 21.2, 20.0),
        cop_fraction=0.66,
        wheel_lock_position_gain=150.0,
        joint_limit_horizon=0.096,
        joint_limit_max_recovery=80.0,
    )
    c.wbc.weights.update(wheel_lock=11.3, point_foot=11.3)
    c.wbc.single_support_weights.update(
        com=7.8,
        swing_wheel=2.1,
        base_orientation=0.3,
        wheel_heading=0.75,
        posture=0.1,
        wheel_lock=11.3,
        point_foot=11.3,
    )
    c.command.start_s = 0.5
    c.command.hold_position_gain = 0.68
    c.criteria.min_steps = 20
    c.criteria.max_com_drift = 0.2
    return c


def _walking_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    if m["steps"] < c.criteria.min_steps:
        reasons.append(f"{m['steps']} steps < {c.criteria.min_steps}")
    if m["com_drift"] > c.criteria.max_com_drift:
        reasons.append(f"CoM drifted {m['com_drift']:.3f} m > {c.criteria.max_com_drift} m")
    if m["max_wheel_rotation_rad"] > c.criteria.max_wheel_rotation_rad:
        reasons.append(
            f"a wheel turned {m['max_wheel_rotation_rad']:.2f} rad > "
            f"{c.criteria.max_wheel_rotation_rad} rad (wheels must stay locked)"
        )
    return reasons


# ------------------------------------------------------------------------------- hybrid-obstacle
def _hybrid_obstacle_defaults() -> ScenarioConfig:
    c = ScenarioConfig(scenario="hybrid-obstacle", duration_s=5.0, supervisor="obstacle")
    _stepping_planner(c)
    c.command.speed = 4.5
    c.command.start_s = 0.3
    c.command.ramp_acceleration = 2.5  # a 4.5 m/s step from rest saturates the wheels (see docs)
    c.obstacle.enabled = True
    c.obstacle.distance = 12.0
    c.criteria.min_speed = 4.0
    return c


def _past(m: Metrics, x_end: float, what: str) -> list[str]:
    return (
        []
        if m["final_x"] > x_end
        else [f"the robot ended at x = {m['final_x']:.2f} m, not past the {what} (x > {x_end:.2f} m)"]
    )


def _hybrid_obstacle_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    if m["obstacle_contacts"]:
        reasons.append(f"{m['obstacle_contacts']} contact(s) with the obstacle")
    if not m["steps"]:
        reasons.append("no step was taken (the hybrid episode was never scheduled)")
    low = m["min_speed_after_reaching"]
    if low is None:
        reasons.append(f"never reached {c.command.speed} m/s")
    elif low < c.criteria.min_speed:
        reasons.append(f"speed fell to {low:.2f} m/s < {c.criteria.min_speed} m/s after reaching v*")
    if m["stance_wheel_lifted"]:
        reasons.append("the stance wheel left the ground during the hybrid episode")
    return reasons + _past(m, c.obstacle.distance + c.obstacle.size_x, "obstacle")


# -------------------------------------------------------------------------------- hybrid-barrier
def _hybrid_barrier_defaults() -> ScenarioConfig:
    """Sidestep by single hybrid steps separated by rolling DS (``SidestepPastWall``): about
    0.03 m/s sideways, so the 0.5 m shift (overlap + half width + margin) takes ≈ 18 s at
    1 m/s. The paper gives no wall distance; ours (22 m) is chosen so that the sequence fits
    before the wall, not from the paper. Continuous hybrid stepping with a lateral command
    (a faster shift) falls after a few steps in this WBC (docs/architecture.md, "Known limits")."""
    c = ScenarioConfig(scenario="hybrid-barrier", duration_s=26.0, supervisor="barrier")
    _stepping_planner(c)
    c.command.speed = 1.0
    c.command.ramp_acceleration = 2.0  # as in rolling
    c.barrier.enabled = True
    c.barrier.distance = 22.0
    c.criteria.max_abs_yaw_rad = 0.3
    return c


def _hybrid_barrier_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    if m["obstacle_contacts"]:
        reasons.append(f"{m['obstacle_contacts']} contact(s) with the barrier")
    if m["max_abs_yaw_rad"] > c.criteria.max_abs_yaw_rad:
        reasons.append(f"|yaw| reached {m['max_abs_yaw_rad']:.2f} rad > {c.criteria.max_abs_yaw_rad} rad")
    need = c.barrier.overlap + c.hybrid.robot_half_width
    if abs(m["lateral_shift"]) < need:
        reasons.append(f"lateral shift {m['lateral_shift']:.2f} m, the wall needs ≥ {need:.2f} m")
    return reasons + _past(m, c.barrier.distance + c.barrier.thickness, "barrier")


# --------------------------------------------------------------------------------- hybrid-trench
def _hybrid_trench_defaults() -> ScenarioConfig:
    c = ScenarioConfig(scenario="hybrid-trench", duration_s=5.0, supervisor="trench")
    _stepping_planner(c)
    c.command.speed = 2.0
    c.command.start_s = 0.3
    c.command.ramp_acceleration = 2.5  # a 2 m/s step from rest saturates the wheels
    c.trench.enabled = True
    c.trench.distance = 5.0
    c.trench.width = 0.3
    return c


def _hybrid_trench_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    if m["trench_drops"]:
        reasons.append(f"a wheel dropped into the trench ({m['trench_drops']} time(s))")
    if not m["steps"]:
        reasons.append("no step was taken (the hybrid episode was never scheduled)")
    return reasons + _past(m, c.trench.distance + c.trench.width, "trench")


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "stand",
            "balance on both wheels with zero command (WBC, estimated state)",
            _stand_defaults,
            _stand_judge,
        ),
        Scenario(
            "rolling",
            "roll from rest to 1.0 m/s on flat ground, paper weights (Fig. 6 top, Fig. 7)",
            _rolling_defaults,
            _rolling_judge,
        ),
        Scenario(
            "rolling-terrain",
            "roll at 1.0 m/s over blind Perlin terrain up to 0.08 m (Fig. 6 bottom)",
            _rolling_terrain_defaults,
            _rolling_terrain_judge,
        ),
        Scenario(
            "walking",
            "walk in place on locked wheels, under-actuated LIPM in x and y (Fig. 10)",
            _walking_defaults,
            _walking_judge,
        ),
        Scenario(
            "hybrid-obstacle",
            "roll at 4.5 m/s, step one wheel over a 0.5×0.5×0.08 m box (Fig. 8)",
            _hybrid_obstacle_defaults,
            _hybrid_obstacle_judge,
        ),
        Scenario(
            "hybrid-barrier",
            "step sideways past a high wall while rolling, no steering (Fig. 9)",
            _hybrid_barrier_defaults,
            _hybrid_barrier_judge,
        ),
        Scenario(
            "hybrid-trench",
            "one wheel steps over a trench while the other rolls on",
            _hybrid_trench_defaults,
            _hybrid_trench_judge,
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; raises ScenarioError listing the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ScenarioError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}") from None
