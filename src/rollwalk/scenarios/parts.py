"""Small parts that scenarios are composed of (dm_control style): commands and supervisors,
arena pieces, pass-criteria pieces and the command's nominal kinematics.

A supervisor plays the role of the operator plus a perception module: it knows the command
schedule and the obstacle layout of the scenario (never the terrain roughness), looks at the
*estimated* state, and drives the gait state machine with events (:class:`GaitEvent`) or an
explicit timetable (:func:`plan_hybrid_window`). It returns the command [v_x*, v_y*, ω*]
(m/s in the robot's heading frame, rad/s) that the motion planner tracks this tick.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from rollwalk.errors import ConfigError, InfeasibleProblemError
from rollwalk.planning.gait import GaitStateMachine, Side, plan_hybrid_window
from rollwalk.planning.swing import obstacle_margin
from rollwalk.references import ContactPhase, LocomotionMode
from rollwalk.robot.state import RobotState
from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.sim.terrain import Box, Terrain, Trench, perlin_heightfield

if TYPE_CHECKING:
    from rollwalk.robot import RobotModel

LOGGER = logging.getLogger("rollwalk.supervisor")

Metrics = dict[str, Any]


# ------------------------------------------------------------------------------ supervisors
class Supervisor(Protocol):
    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        """Command [v_x*, v_y*, ω*] (m/s, m/s, rad/s) at ``t``; may send events to ``gait``."""


class StepCommand:
    """From rest to ``command.speed`` / ``command.lateral_speed`` / ``command.yaw_rate`` at
    ``command.start_s``: a step, or with ``command.ramp_acceleration`` > 0 a ramp of the forward
    command at that rate."""

    def __init__(self, config: ScenarioConfig) -> None:
        self.config = config
        c = config.command
        self._zero = np.zeros(3)
        self._cmd = np.array([c.speed, c.lateral_speed, c.yaw_rate])
        self._out = np.zeros(3)

    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        c = self.config.command
        if t < c.start_s:
            return self._zero
        if c.ramp_acceleration <= 0.0:
            return self._cmd
        out = self._out
        out[:] = self._cmd
        ramp = c.ramp_acceleration * (t - c.start_s)
        if ramp < abs(c.speed):
            out[0] = math.copysign(ramp, c.speed)
        return out


class SwingOverInterval(StepCommand):
    """Roll at the commanded speed and, by itself, time one hybrid episode so that the wheel on
    ``side`` is in the air while it passes world x ∈ [x_start, x_end] (a box or a trench).

    Every tick while rolling it re-times the episode from the estimated wheel position and
    speed (:func:`plan_hybrid_window`) and schedules it once the switch is less than
    ``hybrid.schedule_lookahead_s`` ahead.
    """

    def __init__(
        self,
        config: ScenarioConfig,
        x_start: float,
        x_end: float,
        side: str,
        obstacle_height: float,
        min_speed_fraction: float = 0.8,
        gap: bool = False,
    ) -> None:
        super().__init__(config)
        self.x_start, self.x_end = x_start, x_end
        self.side = Side(side)
        self.obstacle_height = obstacle_height
        self.min_speed = min_speed_fraction * max(config.command.speed, 1e-9)
        # apex above the obstacle top by the clearance plus a little (obstacle_margin needs > )
        self.lift_height = obstacle_height + config.hybrid.lift_clearance + config.hybrid.apex_extra
        self.rise_fraction = config.hybrid.swing_rise_fraction
        # a gap (trench) only needs the wheel centre off the ground over it: no wheel-radius term
        self.gap = gap
        self._next_plan_s = -math.inf
        self.scheduled = False
        self.window = None
        self.failure = ""

    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        cmd = super().command(t, state, gait)
        if self.scheduled or t < self.config.command.start_s:
            return cmd
        cur = gait.current
        if cur.mode is not LocomotionMode.ROLL or cur.phase is not ContactPhase.DS:
            return cmd
        v = float(state.com_velocity_world[0])
        if v < self.min_speed:
            return cmd
        h = self.config.hybrid
        if t < self._next_plan_s:  # re-time every planner tick (well inside the look-ahead)
            return cmd
        self._next_plan_s = t + self.config.planner.planner_dt - 1e-9
        x_wheel = float(state.wheel_centre_position_world[self.side.index, 0])
        window = self._plan(t, x_wheel, v)
        if window is None:
            return cmd
        # fix the timetable a little ahead of the switch: re-timing up to the last tick lets
        # the estimate's noise move the switch from just ahead of now to just behind it
        if window.switch_time_s <= t + max(h.schedule_lookahead_s, self.config.timing.control_dt):
            gait.schedule(window, t)
            self.scheduled, self.window = True, window
            LOGGER.info(
                "hybrid episode scheduled at t = %.3f s: %s wheel swings over x ∈ [%.2f, %.2f] m",
                t,
                self.side.value,
                *window.swing_x_interval,
            )
        return cmd

    def _plan(self, t: float, x_wheel: float, v: float):
        """The hybrid window from now, or None. The swing lasts ``T_s`` if that covers the
        interval at ``v``, else the shortest longer duration (steps of 10 ms) up to
        ``hybrid.max_swing_duration``: the hybrid "step length" is speed × swing time, so a slow
        robot needs a longer swing (the planner's weight shift adapts to it)."""
        p, h = self.config.planner, self.config.hybrid
        Ts = p.step_duration
        while True:
            try:
                if self.gap:
                    margin = obstacle_margin(
                        v, Ts, self.lift_height, self.rise_fraction, 0.0, 0.0, clearance=h.gap_clearance
                    )
                else:
                    margin = obstacle_margin(
                        v,
                        Ts,
                        self.lift_height,
                        self.rise_fraction,
                        self.obstacle_height,
                        p.wheel_radius,
                        clearance=h.lift_clearance,
                    )
                return plan_hybrid_window(
                    x_wheel,
                    v,
                    self.x_start,
                    self.x_end,
                    self.side,
                    Ts,
                    margin + h.extra_margin,
                    t_now=t,
                    weight_shift_duration=h.weight_shift_duration,
                    lead_steps=h.lead_steps,
                    trail_steps=h.trail_steps,
                    first_step_fraction=p.first_step_fraction,
                    lift_height=self.lift_height,
                    rise_fraction=self.rise_fraction,
                )
            except InfeasibleProblemError as exc:
                if "too late" in str(exc):
                    if not self.failure:
                        self.failure = str(exc)
                        LOGGER.warning("cannot time the hybrid episode: %s", exc)
                    return None
                if Ts + 0.01 > h.max_swing_duration + 1e-9:
                    return None
                Ts += 0.01


def across_wheel_path(config: ScenarioConfig, inner: float, outer: float, side: str, what: str) -> None:
    """Raise ConfigError unless ``|y| ∈ [inner, outer]`` (an obstacle's lateral extent on
    ``side``) covers part of that wheel's tyre track at the start (``|y|`` = planner.clearance / 2
    ± half the tyre width): otherwise the wheel steps over nothing, and the run could pass."""
    from rollwalk.scenarios.scenario import _robot

    centre, half_tyre = 0.5 * config.planner.clearance, 0.5 * _robot().wheel_width
    low, high = centre - half_tyre, centre + half_tyre
    if not (inner < high and outer > low):
        raise ConfigError(
            f"{config.scenario}: the {what} spans |y| = {inner:g} … {outer:g} m on the {side}, off the "
            f"{side} wheel's track (|y| = {low:.3f} … {high:.3f} m): the wheel would step over nothing"
        )


def moving_command(config: ScenarioConfig) -> None:
    """Raise ConfigError when ``|command.speed|`` is within ``criteria.max_speed_error`` of 0:
    standing still would then meet the speed criteria, and a rolling run could pass at 0 m."""
    v, tol = config.command.speed, config.criteria.max_speed_error
    if not abs(v) > tol:
        raise ConfigError(
            f"{config.scenario}: command.speed={v:g} m/s is within criteria.max_speed_error={tol:g} m/s "
            "of 0: standing still would pass (use the stand scenario for v* = 0)"
        )


# ------------------------------------------------------------------------------- arena parts
def span(side: str, inner: float, outer: float) -> tuple[float, float]:
    """World y-interval [m] on ``side`` of the centre line between |y| = inner and |y| = outer."""
    return (inner, outer) if side == "left" else (-outer, -inner)


def ground(config: ScenarioConfig, boxes: tuple[Box, ...] = (), trench: Trench | None = None) -> Terrain:
    """The ground (flat, or ``terrain.kind = "perlin"``) with the given boxes and trench."""
    heightfield = None
    if config.terrain.kind == "perlin":
        t = config.terrain
        heightfield = perlin_heightfield(
            t.max_height,
            config.seed if t.seed < 0 else t.seed,
            size_x=t.size_x,
            size_y=t.size_y,
            resolution=t.resolution,
            centre_xy=(0.5 * t.size_x - 2.0, 0.0),
            flat_start_radius=t.flat_start_radius,
        )
    return Terrain(friction=config.friction, heightfield=heightfield, boxes=tuple(boxes), trench=trench)


def base_half_width(robot: RobotModel | None = None) -> float:
    """[m] half the lateral width of the base link's collision boxes (the pelvis of the shipped
    robot, 0.15 m): what must clear a wall beside the path. From the robot's URDF (the default
    robot's is computed once)."""
    if robot is None:
        return _default_base_half_width()
    import pinocchio as pin

    geometry = pin.buildGeomFromUrdf(robot.pin_model, str(robot.urdf_path), pin.GeometryType.COLLISION)
    base = robot.pin_model.getFrameId(robot.base_frame_name)
    widths = [
        float(obj.geometry.halfSide[1])
        for obj in geometry.geometryObjects
        if obj.parentFrame == base and hasattr(obj.geometry, "halfSide")
    ]
    if not widths:
        raise ValueError(f"{robot.urdf_path}: no collision box on the base link {robot.base_frame_name!r}")
    return max(widths)


@lru_cache(maxsize=1)
def _default_base_half_width() -> float:
    from rollwalk.robot import RobotModel

    return base_half_width(RobotModel.default())


# ---------------------------------------------------------------------------- criteria parts
def no_fall(m: Metrics, c: ScenarioConfig) -> list[str]:
    """Failure reasons every scenario shares: a fall, a non-wheel contact, WBC fallbacks, an error."""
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


def past(m: Metrics, x_end: float, what: str) -> list[str]:
    """The robot's CoM must end past ``x_end`` [m]."""
    return (
        []
        if m["final_x"] > x_end
        else [f"the robot ended at x = {m['final_x']:.2f} m, not past the {what} (x > {x_end:.2f} m)"]
    )


# ------------------------------------------------------------------------ command kinematics
def command_time_to(config: ScenarioConfig, x: float) -> float:
    """[s] when a point moving exactly with the forward command (from x = 0 at rest, the ramp
    of ``command.ramp_acceleration`` or a step at ``command.start_s``) reaches ``x`` [m].
    The robot lags this a little (the LQR's rise); scenarios add a margin.

    Raises:
        ConfigError: the command does not move the robot forward.
    """
    c = config.command
    v, a = c.speed, c.ramp_acceleration
    if v <= 0.0:
        raise ConfigError(f"{config.scenario}: command.speed={v} m/s must be > 0 to reach x = {x:.2f} m")
    x = max(x, 0.0)  # behind the start (a negative distance, which validate then refuses): at once
    if a <= 0.0:
        return c.start_s + x / v
    t_ramp = v / a
    d_ramp = 0.5 * a * t_ramp**2
    if x <= d_ramp:
        return c.start_s + math.sqrt(2.0 * x / a)
    return c.start_s + t_ramp + (x - d_ramp) / v


def command_time_at_speed(config: ScenarioConfig) -> float:
    """[s] when the forward command reaches ``command.speed``."""
    c = config.command
    return c.start_s + (abs(c.speed) / c.ramp_acceleration if c.ramp_acceleration > 0.0 else 0.0)


def stepping_planner(config: ScenarioConfig) -> None:
    """Single support for the shipped robot (heavy lower legs): T_s = 0.4 s, and the swing
    aims 1 cm below the contact height so that the wheel is down before the phase ends (the
    swing-wheel tracking lags by a few mm; a wheel still in the air when the WBC starts to
    count on it makes the robot hop)."""
    config.planner = replace(config.planner, step_duration=0.4, touchdown_depth=0.01)


ARRIVAL_MARGIN_S = 0.5  # [s] the nominal command kinematics lead the robot by about the LQR's rise


def passage(config: ScenarioConfig, x: float, what: str) -> tuple[float, str]:
    """([s], why) for ``Scenario.required_duration``: a judged run must last until the robot
    has passed world ``x`` [m] (the far side of ``what``), nominal kinematics plus a margin."""
    need = command_time_to(config, x) + ARRIVAL_MARGIN_S
    v = config.command.speed
    return need, f"at {v:g} m/s the robot passes the {what} (x = {x:g} m) at ≈ {need:.2f} s"
