"""Mode supervisors: the user's command over time and, where obstacles need it, the gait switches.

A supervisor plays the role of the operator plus a perception module: it knows the command
schedule and the obstacle layout of the scenario (never the terrain roughness), looks at the
*estimated* state, and drives the gait state machine with events (:class:`GaitEvent`) or an
explicit timetable (:func:`plan_hybrid_window`). It returns the velocity command [v_x*, v_y*]
that the motion planner tracks this tick.
"""

from __future__ import annotations

import logging
import math
from typing import Protocol

import numpy as np

from rollwalk.errors import InfeasibleProblemError
from rollwalk.planning.gait import (
    GaitEvent,
    GaitStateMachine,
    Side,
    plan_hybrid_window,
    plan_sidestep_episode,
)
from rollwalk.planning.references import ContactPhase, LocomotionMode
from rollwalk.planning.swing import obstacle_margin
from rollwalk.robot.state import RobotState
from rollwalk.scenarios.scenario import ScenarioConfig

LOGGER = logging.getLogger("rollwalk.supervisor")


class Supervisor(Protocol):
    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        """Velocity command [v_x*, v_y*] (m/s) at ``t``; may send events to ``gait``."""


class StepCommand:
    """From rest to ``command.speed`` / ``command.lateral_speed`` at ``command.start_s``: a step,
    or with ``command.ramp_acceleration`` > 0 a ramp of the forward command at that rate."""

    def __init__(self, config: ScenarioConfig) -> None:
        self.config = config
        self._zero = np.zeros(2)
        self._cmd = np.array([config.command.speed, config.command.lateral_speed])
        self._out = np.zeros(2)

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


class WalkInPlace(StepCommand):
    """Switch to walking (wheels locked) at ``command.start_s``. With
    ``command.hold_position_gain`` k > 0 the velocity command also pulls the CoM back to where
    the walk started: ``v* − k (c_xy − c_xy,0)``, each axis clipped to ``±command.hold_max_speed``.
    The footstep MPC (eq. 12) regulates velocity only; without this outer loop the position of a
    walk in place random-walks with every foothold error (tests/planning/test_walking.py)."""

    def __init__(self, config: ScenarioConfig) -> None:
        super().__init__(config)
        self._started = False
        self._origin_xy = np.zeros(2)
        self._hold = np.zeros(2)

    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        c = self.config.command
        if not self._started and t >= c.start_s:
            gait.process_event(GaitEvent.WALK, t)
            self._started = True
            self._origin_xy[:] = state.com_position_world[:2]
        base = super().command(t, state, gait)
        if not self._started or c.hold_position_gain <= 0.0:
            return base
        hold = self._hold
        np.subtract(state.com_position_world[:2], self._origin_xy, out=hold)
        hold *= -c.hold_position_gain
        np.clip(hold, -c.hold_max_speed, c.hold_max_speed, out=hold)
        hold += base
        return hold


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
        self.side = Side.LEFT if side == "left" else Side.RIGHT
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


class SidestepPastWall(StepCommand):
    """Roll forward and, early enough before the wall, shift sideways by a sequence of single
    hybrid steps separated by rolling double support, without steering (yaw held at zero by
    the WBC); then roll on past the wall.

    Continuous hybrid stepping with a lateral velocity command is not stable in this WBC
    (docs/architecture.md, "Known limits"); a single step from rolling DS is. So each episode
    (:func:`plan_sidestep_episode`) is DS weight shift → one single support → rolling DS for
    ``hybrid.sidestep_rest_s`` (the planner recentres the CoM between the wheels). The wheel
    on the side of the shift steps outward by up to ``hybrid.sidestep_step`` (the stance
    widens), then the other wheel steps inward by the same amount (back to the initial width):
    net shift per pair = the step. Pairs repeat until the wheel midpoint has moved by
    ``required_shift``. Rate ≈ step / (2 · (weight shift + T_s + rest)) ≈ 0.03 m/s, so the
    sequence starts far before the wall (at the commanded speed, the time it needs plus
    ``hybrid.sidestep_lead_s``).
    """

    def __init__(self, config: ScenarioConfig, wall_x: float, required_shift: float) -> None:
        super().__init__(config)
        self.wall_x = wall_x
        self.required_shift = required_shift  # signed [m] (negative: to the right)
        self.phase = "approach"
        self.mid0 = math.nan  # wheel-midpoint y at the start [m]
        self.width0 = math.nan  # wheel distance at the start [m]
        self._next_episode_s = -math.inf
        self.episodes: list = []  # the scheduled HybridWindows

    def _episode_period(self) -> float:
        h = self.config.hybrid
        return h.weight_shift_duration + self.config.planner.step_duration + h.sidestep_rest_s

    def time_needed(self) -> float:
        """[s] the whole sidestep sequence, plus the lead."""
        h = self.config.hybrid
        pairs = math.ceil(abs(self.required_shift) / h.sidestep_step - 1e-9)
        return 2 * pairs * self._episode_period() + h.sidestep_lead_s

    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        cmd = super().command(t, state, gait)
        if t < self.config.command.start_s:
            return cmd
        h = self.config.hybrid
        wy = state.wheel_centre_position_world[:, 1]
        yl, yr = float(wy[0]), float(wy[1])
        if math.isnan(self.mid0):
            self.mid0, self.width0 = 0.5 * (yl + yr), yl - yr
        x = float(state.com_position_world[0])
        # time to the wall at the commanded speed (the estimate swings while the LQR accelerates)
        v = max(float(cmd[0]), 0.1)
        if self.phase == "approach" and (self.wall_x - x) / v <= self.time_needed():
            self.phase = "shift"
            LOGGER.info("sidestep sequence starts at t = %.3f s, %.2f m before the wall", t, self.wall_x - x)
        if self.phase != "shift" or t < self._next_episode_s:
            return cmd
        cur = gait.current
        if cur.mode is not LocomotionMode.ROLL or cur.phase is not ContactPhase.DS:
            return cmd
        sign = math.copysign(1.0, self.required_shift)
        lead = Side.RIGHT if sign < 0 else Side.LEFT  # the wheel on the side of the shift
        widened = (yl - yr) - self.width0
        remaining = abs(self.required_shift) - sign * (0.5 * (yl + yr) - self.mid0)
        tol = 0.01
        if widened > tol:  # the other wheel steps inward: back to the initial width
            side, y_shift = lead.other, sign * widened
        elif remaining > tol:  # the leading wheel steps outward (and restores a narrowed stance)
            step = min(h.sidestep_step, remaining) - widened
            step = min(step, self.config.planner.d_max - 0.02 - (yl - yr))
            side, y_shift = lead, sign * step
        else:
            self.phase = "done"
            LOGGER.info(
                "sidestep done at t = %.3f s after %d episodes, %.2f m before the wall",
                t,
                len(self.episodes),
                self.wall_x - x,
            )
            return cmd
        window = plan_sidestep_episode(
            t, side, self.config.planner.step_duration, y_shift, weight_shift_duration=h.weight_shift_duration
        )
        gait.schedule(window, t)
        self.episodes.append(window)
        self._next_episode_s = window.end_s + h.sidestep_rest_s
        LOGGER.info(
            "sidestep episode %d at t = %.3f s: %s wheel lands %+.3f m sideways",
            len(self.episodes),
            t,
            side.value,
            y_shift,
        )
        return cmd


def make_supervisor(config: ScenarioConfig) -> Supervisor:
    """The supervisor a scenario configuration asks for."""
    kind = config.supervisor
    if kind == "command":
        return StepCommand(config)
    if kind == "walk":
        return WalkInPlace(config)
    if kind == "obstacle":
        o = config.obstacle
        return SwingOverInterval(config, o.distance, o.distance + o.size_x, o.side, o.height)
    if kind == "trench":
        tr = config.trench
        return SwingOverInterval(config, tr.distance, tr.distance + tr.width, tr.side, 0.0, gap=True)
    if kind == "barrier":
        b = config.barrier
        robot_half_width = config.hybrid.robot_half_width
        shift = b.overlap + robot_half_width + config.hybrid.wall_margin
        return SidestepPastWall(config, b.distance, -shift if b.side == "left" else shift)
    raise ValueError(f"unknown supervisor {kind!r}")
