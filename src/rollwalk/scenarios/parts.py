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
from dataclasses import dataclass, replace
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


def stopping_distance(config: ScenarioConfig, v: float) -> float:
    """[m] how far the robot's front travels from a brake command at speed ``v`` [m/s] (a ramp
    to 0 at ``a`` = ``hybrid.brake_deceleration`` from the robot's speed) to rest, plus
    ``hybrid.brake_margin``: the command's ``v²/(2a)``, the robot's lag ``v·τ``
    (``hybrid.brake_lag_s``), and the Cart-LIPM's lean: to decelerate at ``a`` the wheel runs
    ``a·z_c/g`` ahead of the CoM, and while the command ramps up it is as far behind it
    (``2·a·z_c/g`` in all)."""
    h, p = config.hybrid, config.planner
    v, a = max(v, 0.0), h.brake_deceleration
    lean = 2.0 * a * p.com_height / p.gravity
    return v * v / (2.0 * a) + v * h.brake_lag_s + lean + h.brake_margin


def brake_command(
    cmd: np.ndarray, config: ScenarioConfig, since_s: float, from_speed: float, t: float
) -> np.ndarray:
    """A copy of ``cmd`` braking: the forward command ramps from ``from_speed`` [m/s] at
    ``since_s`` to 0 at ``hybrid.brake_deceleration``; the other components 0."""
    out = np.array(cmd, dtype=float)
    out[0] = max(0.0, from_speed - config.hybrid.brake_deceleration * (t - since_s))
    out[1:] = 0.0
    return out


class SwingOverInterval(StepCommand):
    """Roll at the commanded speed and, by itself, time one hybrid episode so that the wheel on
    ``side`` is in the air while it passes world x ∈ [x_start, x_end] (a box or a trench); or,
    when that cannot be done in time, brake to a stop before it.

    Every planner tick while rolling it re-times the episode from the estimated wheel position
    and speed (:func:`plan_hybrid_window`, constant speed) and schedules it once the switch is
    less than ``hybrid.schedule_lookahead_s`` ahead. Three rules make the timing hold for any
    placement and speed:

    * **A constant speed for the episode.** The window assumes one speed from the switch to
      touchdown. Once the switch is less than ``hybrid.settle_s`` ahead (≈ 3 time constants of
      the rolling LQR's velocity response) the command is held where it is, so the robot has
      settled on it by the switch; the ramp to v* resumes when the episode ends. A box close to
      the start is therefore stepped over at the speed the robot has reached, not at v*.
    * **The swing covers the box at the current speed.** The wheel rises (and descends) in a
      fixed time ``hybrid.swing_rise_fraction · planner.step_duration``; a swing of ``T_s`` is
      clear of the box for ``T_s − 2·t_up``, while the wheel travels ``v·T_s``. The shortest
      ``T_s`` (≥ the planner's, 10 ms steps) with ``v·(T_s − 2 t_up) ≥ box + 2·(r + margin)``
      is used, up to ``hybrid.max_swing_duration``: a slow robot needs a longer swing at the
      apex, not a slower rise.
    * **Never into the obstacle.** Each tick it compares the gap from the blocked wheel's front
      to the obstacle with the stopping distance ``v²/(2 a) + v·τ + margin`` (``a`` =
      ``hybrid.brake_deceleration``, ``τ`` = ``hybrid.brake_lag_s``, the robot's lag behind the
      command, margin ``hybrid.brake_margin``). Once the gap is that short and no window can be
      planned (too late, a swing too short for the box at this speed, the gait not rolling), it
      ramps the command from the robot's speed to 0 at ``a`` and records why (:meth:`report`:
      ``obstacle_abort_reason``); with a window it is committed.
    """

    def __init__(
        self,
        config: ScenarioConfig,
        x_start: float,
        x_end: float,
        side: str,
        obstacle_height: float,
        gap: bool = False,
        what: str = "obstacle",
    ) -> None:
        super().__init__(config)
        h, p = config.hybrid, config.planner
        self.x_start, self.x_end = x_start, x_end
        self.side = Side(side)
        self.obstacle_height = obstacle_height
        self.what = what
        # the swing wheel reaches only hybrid.swing_tracking of the reference lift (the WBC's
        # swing task gives way to the CoM's): the reference asks need / tracking, so that the
        # wheel achieves the obstacle top + clearance, and the apex a little more
        k = h.swing_tracking
        # a gap (trench) only needs the wheel centre off the ground over it: no wheel-radius term
        need = h.gap_clearance if gap else obstacle_height + h.lift_clearance
        self.lift_height = need / k + h.apex_extra
        # the rise (and descent) takes a fixed time: the nominal step's share
        self.rise_time = h.swing_rise_fraction * p.step_duration
        self.gap = gap
        # [s] from lift-off until the wheel is clear (at 1 m/s the margin is t_up metres)
        self.t_up = obstacle_margin(
            1.0, p.step_duration, self.lift_height, h.swing_rise_fraction, need / k, 0.0, clearance=0.0
        )
        self.fixed_margin = h.extra_margin + (0.0 if gap else p.wheel_radius)
        self._next_plan_s = -math.inf
        self.scheduled = False
        self.window = None
        self.window_speed = math.nan  # [m/s] the speed the scheduled window was timed for
        self.failure = ""  # the latest reason no window could be planned
        self.hold_speed: float | None = None  # [m/s] command held (episode at a constant speed)
        self.hold_since_s = math.nan
        self.hold_until_s = math.inf
        self.brake_since_s: float | None = None
        self.brake_from = 0.0  # [m/s] the command when braking began
        self.abort_reason = ""
        self.abort_gap = math.nan  # [m] wheel front to obstacle when braking began
        self.abort_speed = math.nan  # [m/s] estimated speed then

    # ------------------------------------------------------------------ kinematics
    def stopping_distance(self, v: float) -> float:
        """[m] :func:`stopping_distance` for this supervisor's config."""
        return stopping_distance(self.config, v)

    def swing_duration(self, v: float) -> float:
        """[s] the shortest swing (≥ ``planner.step_duration``, 10 ms steps) that keeps the wheel
        clear over the interval at ``v``; inf when none up to ``hybrid.max_swing_duration``."""
        T0, h = self.config.planner.step_duration, self.config.hybrid
        need = (self.x_end - self.x_start + 2.0 * self.fixed_margin) / v + 2.0 * self.t_up
        Ts = T0 if need <= T0 else T0 + 0.01 * math.ceil((need - T0) / 0.01 - 1e-9)
        return Ts if Ts <= h.max_swing_duration + 1e-9 else math.inf

    # ------------------------------------------------------------------ the command
    def _shaped(self, t: float, cmd: np.ndarray) -> np.ndarray:
        if self.brake_since_s is None and self.hold_speed is None:
            return cmd
        if self.brake_since_s is not None:
            return brake_command(cmd, self.config, self.brake_since_s, self.brake_from, t)
        out = np.array(cmd, dtype=float)
        if t < self.hold_until_s:
            out[0] = min(out[0], self.hold_speed)
        else:  # the episode is over: the ramp resumes from the held speed
            a = self.config.command.ramp_acceleration
            if a > 0.0:
                out[0] = min(out[0], self.hold_speed + a * (t - self.hold_until_s))
        return out

    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        cmd = self._shaped(t, super().command(t, state, gait))
        if self.scheduled or self.brake_since_s is not None or t < self.config.command.start_s:
            return cmd
        if t < self._next_plan_s:  # re-time every planner tick (well inside the look-ahead)
            return cmd
        self._next_plan_s = t + self.config.planner.planner_dt - 1e-9
        h = self.config.hybrid
        v = float(state.com_velocity_world[0])
        x_wheel = float(state.wheel_centre_position_world[self.side.index, 0])
        gap = self.x_start - (x_wheel + self.config.planner.wheel_radius)
        cur = gait.current
        window = None
        if cur.mode is not LocomotionMode.ROLL or cur.phase is not ContactPhase.DS:
            self.failure = f"the gait is in {cur.mode.name}/{cur.phase.name}, not rolling"
        elif v <= 0.05:
            self.failure = f"the robot is not moving forward (v = {v:.2f} m/s)"
        else:
            window = self._plan(t, x_wheel, v)
        if gap <= self.stopping_distance(v) and window is None:
            self._brake(t, float(cmd[0]), v, gap)
            return self._shaped(t, cmd)
        if window is None:
            return cmd
        # (inside the stopping distance with a window it is committed; the ramp may go on until
        # the hold: re-timed every tick, the switch moves by < 0.02 s a tick, never into the past)
        if self.hold_speed is None and window.switch_time_s <= t + h.settle_s:
            self.hold_speed, self.hold_since_s = float(cmd[0]), t
            LOGGER.info("command held at %.2f m/s from t = %.3f s (episode ahead)", self.hold_speed, t)
        # fix the timetable a little ahead of the switch: re-timing up to the last tick lets
        # the estimate's noise move the switch from just ahead of now to just behind it
        if window.switch_time_s <= t + max(h.schedule_lookahead_s, self.config.timing.control_dt):
            gait.schedule(window, t)
            self.scheduled, self.window, self.window_speed = True, window, v
            if self.hold_speed is None:
                self.hold_speed, self.hold_since_s = float(cmd[0]), t
            # the ramp resumes once the planner has recentred the CoM between the wheels
            self.hold_until_s = window.end_s + self.config.planner.ds_settle_duration
            LOGGER.info(
                "hybrid episode scheduled at t = %.3f s at %.2f m/s: %s wheel swings %.2f s "
                "over x ∈ [%.2f, %.2f] m",
                t,
                v,
                self.side.value,
                window.swing_end_s - window.swing_start_s,
                *window.swing_x_interval,
            )
        return cmd

    def _brake(self, t: float, command_now: float, v: float, gap: float) -> None:
        # from the robot's speed (it lags a ramping command): never ask for more than it has
        self.brake_since_s, self.brake_from = t, max(min(command_now, v), 0.0)
        self.abort_gap, self.abort_speed = gap, v
        self.abort_reason = (
            f"braked at t = {t:.2f} s, {gap:.2f} m before the {self.what} at {v:.2f} m/s "
            f"(stopping distance {self.stopping_distance(v):.2f} m): {self.failure or 'no hybrid window'}"
        )
        LOGGER.warning("cannot clear the %s: %s", self.what, self.abort_reason)

    def _plan(self, t: float, x_wheel: float, v: float):
        """The hybrid window from now at speed ``v``, or None (``self.failure`` says why)."""
        p, h = self.config.planner, self.config.hybrid
        if v < h.min_episode_speed:
            self.failure = (
                f"at {v:.2f} m/s, below hybrid.min_episode_speed = {h.min_episode_speed:g} m/s "
                "(single hybrid episodes at 1.0-1.5 m/s fell after the landing)"
            )
            return None
        Ts = self.swing_duration(v)
        if not math.isfinite(Ts):
            L = self.x_end - self.x_start
            self.failure = (
                f"at {v:.2f} m/s a swing over the {L:g} m {self.what} would last longer than "
                f"hybrid.max_swing_duration = {h.max_swing_duration:g} s"
            )
            return None
        try:
            return plan_hybrid_window(
                x_wheel,
                v,
                self.x_start,
                self.x_end,
                self.side,
                Ts,
                self.fixed_margin + v * self.t_up,
                t_now=t,
                weight_shift_duration=h.weight_shift_duration,
                lead_steps=h.lead_steps,
                trail_steps=h.trail_steps,
                first_step_fraction=p.first_step_fraction,
                lift_height=self.lift_height,
                rise_fraction=min(0.5, self.rise_time / Ts),
            )
        except InfeasibleProblemError as exc:
            self.failure = str(exc)
            return None

    def report(self) -> dict[str, Any]:
        """Figures of the supervisor for the metrics (``rollwalk.outputs.finalize_metrics``)."""
        w = self.window
        return {
            "obstacle_abort_reason": self.abort_reason or None,
            "obstacle_abort_gap_m": None if math.isnan(self.abort_gap) else self.abort_gap,
            "hybrid_window_speed": None if w is None else self.window_speed,
            "hybrid_swing_duration_s": None if w is None else w.swing_end_s - w.swing_start_s,
            "command_held_at": self.hold_speed,
        }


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


def base_half_length(robot: RobotModel | str | None = None) -> float:
    """[m] half the forward length of the collision boxes fixed to the base (from the URDF, as
    :func:`base_half_width`): how far the base reaches ahead of its origin."""
    return _base_half_extent(robot, 0)


def base_half_width(robot: RobotModel | str | None = None) -> float:
    """[m] half the lateral width of the collision boxes fixed to the base link (the pelvis of
    the shipped robot, 0.15 m; with the torso variant's upper body 0.175 m): what must clear a
    wall beside the path. ``robot`` is a model, a robot name or spec path (``config.robot``),
    or None for the shipped robot; a name's value is computed once."""
    return _base_half_extent(robot, 1)


def _base_half_extent(robot: RobotModel | str | None, axis: int) -> float:
    if robot is None or isinstance(robot, str):
        return _named_base_half_extent(robot, axis)
    import pinocchio as pin

    geometry = pin.buildGeomFromUrdf(robot.pin_model, str(robot.urdf_path), pin.GeometryType.COLLISION)
    base_joint = robot.pin_model.frames[robot.pin_model.getFrameId(robot.base_frame_name)].parentJoint
    widths = [  # the boxes of every link fixed to the base (Pinocchio lumps them on its joint)
        float(obj.geometry.halfSide[axis])
        for obj in geometry.geometryObjects
        if obj.parentJoint == base_joint and hasattr(obj.geometry, "halfSide")
    ]
    if not widths:
        raise ValueError(f"{robot.urdf_path}: no collision box on the base link {robot.base_frame_name!r}")
    return max(widths)


@lru_cache(maxsize=8)
def _named_base_half_extent(name: str | None, axis: int) -> float:
    from rollwalk.robot.catalog import robot_model
    from rollwalk.robot.spec import DEFAULT_ROBOT

    return _base_half_extent(robot_model(name or DEFAULT_ROBOT), axis)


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


@dataclass(frozen=True)
class Rehearsal:
    """What a supervisor does to a point that moves exactly with its command (no lag, no noise):
    the nominal kinematics of a scenario whose command the supervisor shapes (held speed during
    a hybrid episode, braking). Times [s]; None: it did not happen."""

    passed_s: float | None  # the point passed ``x_end``
    speed_reached_s: float | None  # the command last came back to ``command.speed``
    stopped_s: float | None  # the command came to rest after braking
    abort_reason: str  # why the supervisor braked ("" if it did not)
    episode_speed: float | None  # [m/s] the speed the hybrid episode was timed for
    final_x: float  # [m] where the point ended


class _PointState:
    """The estimated quantities the obstacle supervisors read (CoM, base, wheels), for a point at
    ``x``: upright, its wheels ``clearance`` [m] apart about the CoM, which does not move
    sideways (what the supervisors' capture test, :func:`capture_step.landing_captures`, reads)."""

    def __init__(self, clearance: float) -> None:
        self.com_velocity_world = np.zeros(3)
        self.com_position_world = np.zeros(3)
        self.base_position_world = np.zeros(3)
        self.base_quaternion_xyzw = np.array([0.0, 0.0, 0.0, 1.0])
        self.wheel_centre_position_world = np.zeros((2, 3))
        self.wheel_centre_position_world[:, 1] = (0.5 * clearance, -0.5 * clearance)

    def at(self, x: float, v: float) -> _PointState:
        self.com_velocity_world[0] = v
        self.com_position_world[0] = x
        self.base_position_world[0] = x
        self.wheel_centre_position_world[:, 0] = x
        return self


def rehearse(config: ScenarioConfig, supervisor: Supervisor, x_end: float) -> Rehearsal:
    """Run ``supervisor`` (fresh) on a point moving with its forward command from x = 0 at rest,
    every ``planner.planner_dt``, until it has passed ``x_end`` [m] with the command back at
    ``command.speed``, or braked to rest. The obstacle scenarios' durations follow from it."""
    v_star = config.command.speed
    dt = config.planner.planner_dt
    gait = GaitStateMachine.from_config(config.planner)
    point = _PointState(config.planner.clearance)
    horizon = 3.0 * command_time_to(config, x_end) + 30.0
    quiet, LOGGER.disabled = LOGGER.disabled, True  # a rehearsal, not the run: nothing to report
    try:
        return _rehearse(config, supervisor, x_end, gait, point, horizon, dt, v_star)
    finally:
        LOGGER.disabled = quiet


def _rehearse(config, supervisor, x_end, gait, point, horizon, dt, v_star) -> Rehearsal:
    x = v = 0.0
    passed = reached = stopped = None
    t = 0.0
    while t < horizon:
        cmd = supervisor.command(t, point.at(x, v), gait)
        gait.update(t)
        v_cmd = float(cmd[0])
        if v_cmd >= v_star - 1e-9 and (reached is None or v < v_star - 1e-9):
            reached = t
        v = v_cmd
        x += v * dt
        if passed is None and x > x_end:
            passed = t
        braking = getattr(supervisor, "brake_since_s", None) is not None
        if braking and v <= 0.0:
            stopped = t
            break
        if passed is not None and reached is not None and v >= v_star - 1e-9 and t > reached:
            break
        t += dt
    return Rehearsal(
        passed,
        reached,
        stopped,
        getattr(supervisor, "abort_reason", ""),
        getattr(supervisor, "window_speed", None) if getattr(supervisor, "scheduled", False) else None,
        x,
    )


def validate_before_rehearsal(config: ScenarioConfig, duration_s: float) -> None:
    """Raise the one-line ConfigError of :meth:`ScenarioConfig.validate` before a rehearsal
    (which runs before ``Scenario.prepare`` validates) could fail on bad input in its own way."""
    if config.duration_s is None:
        import copy

        probe = copy.deepcopy(config)
        probe.duration_s = duration_s
        probe.validate()


def rehearsed_duration(config: ScenarioConfig, supervisor: Supervisor, x_end: float, minimum: float) -> float:
    """[s] default duration of an obstacle scenario: the rehearsal (:func:`rehearse`) until the
    point has passed ``x_end`` and is back at v* (or has stopped), plus ``criteria.past_obstacle_s``."""
    r = rehearse(config, supervisor, x_end)
    if r.stopped_s is not None:
        end = r.stopped_s
    else:
        end = max(r.passed_s or 0.0, r.speed_reached_s or 0.0)
    return max(minimum, math.ceil((end + config.criteria.past_obstacle_s) / 0.5 - 1e-9) * 0.5)


def rehearsed_passage(
    config: ScenarioConfig, supervisor: Supervisor, x_end: float, what: str
) -> tuple[float, str]:
    """As :func:`passage` on the rehearsal: ([s], why) for ``Scenario.required_duration``."""
    r = rehearse(config, supervisor, x_end)
    v = config.command.speed
    if r.stopped_s is not None:
        return (
            r.stopped_s,
            f"at {v:g} m/s the supervisor brakes before the {what} and stops at ≈ {r.stopped_s:.2f} s",
        )
    if r.passed_s is None:
        return passage(config, x_end, what)
    need = r.passed_s + ARRIVAL_MARGIN_S
    return need, f"at {v:g} m/s the robot passes the {what} (x = {x_end:g} m) at ≈ {need:.2f} s"


def hybrid_gait(c: ScenarioConfig) -> None:
    """Single support for the shipped robot (heavy lower legs), one set for the continuous
    hybrid gait (``hybrid-walk``, ``hybrid-barrier``) and the single hybrid episodes
    (``hybrid-obstacle``, ``hybrid-trench``; :func:`single_episodes`): ALIP footsteps,
    T_s = 0.2 s (the capture steps' too), the swing landing half the sagittal capture offset
    ahead, in single support a CoM weight of 3, the base's roll and pitch loose (0.3) and its
    heading held (``base_yaw``, 3), the touchdown settle of the estimator
    (docs/architecture.md, "Continuous hybrid stepping", measures each). ``hybrid-walk`` adds
    the lateral command's integral action.

    Why 0.2 s: a foothold error grows ×e^{ω T_s} a step (2.35 at 0.2 s, 2.90 at 0.25 s) and the
    periodic gait's sway and stride shrink with T_s, so the steps keep off ``d_max`` at a fast
    lateral command. ``hybrid-walk`` at ±0.3 m/s, 1 m/s, seeds 0–4, PyBullet: T_s 0.15 / 0.175 /
    0.2 / 0.225 s pass 0 / 7 / 9 / 9 of 10 (0.15 s: the swing is too fast, the forward speed
    runs 12–20 % over); over the grid ẋ* 0.5/1/2 × ẏ* ±0.3, 0.25 s passed 7/30, 0.2 s 27/30."""
    c.planner = replace(c.planner, step_duration=0.2, stepping_model="alip", hybrid_capture_x_gain=0.5)
    c.estimator = replace(c.estimator, touchdown_settle_s=0.05)
    c.wbc.single_support_weights.update(com=3.0, base_orientation=0.3, base_yaw=3.0)
    c.wbc.single_support_levels.update(base_yaw=1)


def single_episodes(config: ScenarioConfig) -> None:
    """:func:`hybrid_gait`, and the swing aims 1 cm below the contact height so that the wheel
    is down before a single episode's last step ends (the swing-wheel tracking lags; a wheel
    still in the air when the rolling DS starts to count on it makes the robot hop). Each
    episode's swing lasts what the obstacle needs (:class:`SwingOverInterval`), at least T_s."""
    hybrid_gait(config)
    config.planner = replace(config.planner, touchdown_depth=0.01)


ARRIVAL_MARGIN_S = 0.5  # [s] the nominal command kinematics lead the robot by about the LQR's rise


def passage(config: ScenarioConfig, x: float, what: str) -> tuple[float, str]:
    """([s], why) for ``Scenario.required_duration``: a judged run must last until the robot
    has passed world ``x`` [m] (the far side of ``what``), nominal kinematics plus a margin."""
    need = command_time_to(config, x) + ARRIVAL_MARGIN_S
    v = config.command.speed
    return need, f"at {v:g} m/s the robot passes the {what} (x = {x:g} m) at ≈ {need:.2f} s"
