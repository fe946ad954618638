"""``hybrid-barrier``: step sideways past a high wall while rolling, without steering (Fig. 9).

The paper's way (``barrier.method = "gait"``, :class:`ShiftByGait`): the supervisor commands a
lateral velocity ``barrier.lateral_speed`` and the continuous hybrid gait (``hybrid-walk``: the
stance wheel rolls, the footstep MPC places each step from v_y*) shifts the robot past the wall;
then back to rolling. The older variant (``barrier.method = "single-steps"``,
:class:`SidestepPastWall`) shifts by single hybrid steps separated by rolling double support,
each landing at a lateral offset from its lift-off (the planner's general
``PhaseInterval.landing_y_offset`` input, :func:`plan_sidestep_episode`): about ten times slower.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from rollwalk.errors import ConfigError
from rollwalk.models.lipm import LIPM
from rollwalk.planning.capture_step import landing_captures
from rollwalk.planning.gait import GaitEvent, GaitStateMachine, HybridWindow, PhaseInterval, Side
from rollwalk.references import ContactPhase, LocomotionMode
from rollwalk.robot.state import RobotState
from rollwalk.scenarios import hybrid_walk, parts
from rollwalk.scenarios.base import Metrics, Scenario, ceil_to
from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.sim.terrain import Box

if TYPE_CHECKING:
    from rollwalk.sim.terrain import Terrain

LOGGER = logging.getLogger("rollwalk.supervisor")


def plan_sidestep_episode(
    t_now: float,
    side: Side,
    Ts: float,
    y_shift: float,
    *,
    weight_shift_duration: float = 0.8,
    lift_height: float | None = None,
    rise_fraction: float | None = None,
) -> HybridWindow:
    """One hybrid sidestep episode from ``t_now``: DS weight shift onto the other wheel, a single
    support of ``Ts`` in which ``side``'s wheel lands ``y_shift`` [m] from where it lifted off
    (:attr:`PhaseInterval.landing_y_offset`, in place of the footstep MPC's foothold), then rolling
    DS (the planner's capture-point settle recentres the CoM between the wheels). Alternating
    an outward step of one wheel and an inward step of the other shifts the robot sideways by
    the step without turning. ``swing_x_interval`` is NaN (no obstacle under the swing).

    Raises:
        ValueError: non-finite input or ``Ts``/``weight_shift_duration`` not > 0.
    """
    values = (t_now, Ts, y_shift, weight_shift_duration)
    if not all(math.isfinite(x) for x in values):
        raise ValueError(f"plan_sidestep_episode: inputs must be finite, got {values}")
    if Ts <= 0.0 or weight_shift_duration <= 0.0:
        raise ValueError("Ts and weight_shift_duration must be > 0")
    t_ss = t_now + weight_shift_duration
    phases = (
        PhaseInterval(LocomotionMode.HYBRID, ContactPhase.DS, t_now, t_ss, True),
        PhaseInterval(
            LocomotionMode.HYBRID,
            side.stance_phase_when_swinging,
            t_ss,
            t_ss + Ts,
            False,
            lift_height,
            rise_fraction,
            float(y_shift),
        ),
    )
    return HybridWindow(side, t_now, t_ss, t_ss + Ts, (math.nan, math.nan), phases)


# The wind-down's margin, in capture-trigger insets: the stepping hands over to a rolling DS in
# which the capture trigger watches the same capture point, so the handover needs a stricter
# margin than the trigger's (hysteresis). At the trigger's own inset the shift (0.2 s steps,
# wall at 5 m, seed 0, both simulators) rolled with ξ 0.035 m inside the right wheel's line and
# a capture step fired 12 ms later.
WIND_DOWN_INSET_FACTOR = 2.0


def front_gap(config: ScenarioConfig, wall_x: float, state: RobotState) -> float:
    """[m] from the robot's front (the base's or a wheel's, whichever is ahead) to the wall at
    world ``wall_x``."""
    base = float(state.base_position_world[0]) + parts.base_half_length(config.robot)
    wheels = float(np.max(state.wheel_centre_position_world[:, 0])) + config.planner.wheel_radius
    return wall_x - max(base, wheels)


class ShiftByGait(parts.StepCommand):
    """The paper's barrier supervisor: roll up to v*, switch to the continuous hybrid gait
    (``hybrid-walk``'s: LS/RS with the stance wheel rolling, no DS between steps) and command
    a lateral velocity away from the wall (:meth:`lateral_speed`: ``barrier.lateral_speed``, or
    faster when the wall is near) until the CoM has moved by
    ``required_shift``; then the lateral command returns to 0 and the gait steps on until a
    step's landing captures the robot (:meth:`_wind_down`, at least one more step), and rolls at
    the end of it (the planner's capture-point settle recentres the CoM in DS).

    Never into the wall: on the last tick from which a brake still stops before the wall (the
    phase under way and one more step, then :func:`parts.stopping_distance`), it goes on only if
    the rest of the shift at the commanded lateral speed ends at least ``hybrid.brake_margin``
    before the wall; otherwise the gait returns to rolling (as at the end of a shift) and, once
    in rolling DS, the forward command brakes to 0 (:func:`parts.brake_command`; braking while
    stepping fell: sagittal forces in point-foot single support are what the WBC holds worst);
    :meth:`report` gives the reason (``obstacle_abort_reason``).
    """

    def __init__(
        self, config: ScenarioConfig, wall_x: float, required_shift: float, what: str = "wall"
    ) -> None:
        super().__init__(config)
        self.wall_x = wall_x
        self.required_shift = required_shift  # signed [m] (negative: to the right)
        self.what = what  # the obstacle's name in messages
        self.start_s = hybrid_walk.stepping_start_s(config)
        self.phase = "approach"  # → "shift" → "done", or → "braking"
        self.y0 = math.nan  # CoM y when the gait was requested [m]
        self.shift_start_s = math.nan
        self.shift_done_s = math.nan
        self.brake_since_s: float | None = None
        self.brake_from = 0.0
        self.abort_reason = ""
        self.abort_gap = math.nan
        self.committed = False  # past the last point to brake, with the shift ending in time
        self._roll_after_step: int | None = None  # back to rolling after this step, once captured
        self._omega = LIPM(config.planner.com_height, config.planner.gravity).omega  # [1/s]
        self._command = np.zeros(3)

    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        out = self._command
        out[:] = super().command(t, state, gait)
        out[1] = 0.0
        self._wind_down(gait, t, state)
        if self.phase == "braking":
            cur = gait.current
            rolling = cur.mode is LocomotionMode.ROLL and cur.phase is ContactPhase.DS
            if self.brake_since_s is None and rolling:
                self.brake_since_s = t  # back in rolling DS: brake now (not while stepping)
            if self.brake_since_s is None:
                out[0] = self.brake_from  # the speed held to the end of the stepping
                return out
            return parts.brake_command(out, self.config, self.brake_since_s, self.brake_from, t)
        if self.phase == "approach":
            if t < self.start_s:
                return out
            hybrid_walk.start_hybrid_gait(gait, t, self.required_shift)
            self.phase, self.shift_start_s = "shift", t
            self.y0 = float(state.com_position_world[1])
            LOGGER.info("lateral shift by the hybrid gait starts at t = %.3f s", t)
        if self.phase != "shift":
            return out
        sign = math.copysign(1.0, self.required_shift)
        shifted = sign * (float(state.com_position_world[1]) - self.y0)
        if shifted >= abs(self.required_shift):
            self.phase, self.shift_done_s = "done", t
            self._end_stepping(gait, t)
            LOGGER.info("lateral shift done at t = %.3f s (%.2f m)", t, shifted)
            return out
        v_est = max(float(state.com_velocity_world[0]), 0.0)
        gap = front_gap(self.config, self.wall_x, state)
        phase_left = gait.status().time_left_s  # of the phase under way (weight shift or step)
        remaining = abs(self.required_shift) - shifted
        speed = self.lateral_speed(remaining, gap, max(v_est, float(out[0])), phase_left, t)
        time_left = phase_left + self.config.planner.step_duration  # then one step at zero lateral command
        stop = parts.stopping_distance(self.config, v_est)
        if not self.committed and gap - v_est * time_left <= stop:
            # the last tick from which a brake still stops before the wall: go on only if the
            # rest of the shift, at the commanded lateral speed, ends before the wall
            left = remaining / speed + time_left
            clearance = gap - v_est * left
            if clearance >= self.config.hybrid.brake_margin:
                self.committed = True
                LOGGER.info("committed to the shift at t = %.3f s (%.2f m to spare)", t, clearance)
            else:
                self.phase = "braking"
                self.brake_from = min(float(out[0]), v_est)
                self.abort_gap = gap
                self.abort_reason = (
                    f"braked at t = {t:.2f} s, {gap:.2f} m before the {self.what} at {v_est:.2f} m/s: "
                    f"the gait had shifted {shifted:.2f} of {abs(self.required_shift):.2f} m, and the rest "
                    f"({left:.2f} s) "
                    f"would end {clearance:.2f} m before the {self.what}'s face (< hybrid.brake_margin "
                    f"{self.config.hybrid.brake_margin:g} m)"
                )
                LOGGER.warning("cannot clear the %s: %s", self.what, self.abort_reason)
                self._end_stepping(gait, t)
                out[0] = self.brake_from
                return out
        out[1] = sign * speed
        return out

    def _end_stepping(self, gait: GaitStateMachine, t: float) -> None:
        """Back to rolling: at once from the weight shift; from single support at the end of
        the first step, after the one under way, whose landing captures the robot (the
        footstep MPC, at zero lateral command, stops the sideways motion by stepping, a point
        foot's only lever; :meth:`_wind_down`)."""
        status = gait.status()
        if status.current.phase is ContactPhase.DS:
            gait.process_event(GaitEvent.ROLL, t)
        else:
            self._roll_after_step = status.step_index

    def _wind_down(self, gait: GaitStateMachine, t: float, state: RobotState) -> None:
        """Half-way through each step after the shift's last, ask whether the double support
        it lands in will hold the robot (:func:`capture_step.landing_captures`, the test that
        ends a push recovery, with twice its margin: ``WIND_DOWN_INSET_FACTOR``); if so, roll on
        at its end. A fixed "one more step" ended the shift with the capture point 0.03 m inside
        a 0.13 m stance (MuJoCo, wall on the left, with the Cart-LIPM MPC), and the robot fell.
        After ``capture_step.max_steps`` more steps it rolls on whatever the prediction says
        (logged)."""
        if self._roll_after_step is None:
            return
        status = gait.status()
        cur = status.current
        extra = status.step_index - self._roll_after_step
        if extra <= 0 or cur.phase is ContactPhase.DS:
            return
        if status.time_left_s > 0.5 * cur.duration_s:
            return
        c = self.config
        inset = WIND_DOWN_INSET_FACTOR * c.capture_step.trigger_inset
        captured = landing_captures(state, cur, t, self._omega, c.planner.clearance, inset)
        if not captured and extra < c.capture_step.max_steps:
            return
        if not captured:
            LOGGER.warning("back to rolling after %d steps at zero lateral command, not captured", extra)
        gait.process_event(GaitEvent.ROLL, t)  # at the end of this step
        self._roll_after_step = None

    def lateral_speed(
        self, remaining: float, gap: float, speed_x: float, time_left: float, t: float
    ) -> float:
        """[m/s] the lateral command: ``barrier.lateral_speed``, or faster (up to
        ``barrier.max_lateral_speed``) when the ``remaining`` shift [m] would otherwise end later
        than ``barrier.shift_time_s`` after the gait request, or, counted as the commit test
        counts it (the phase under way, ``time_left`` [s], the shift, one more step), less than
        1.5 ``hybrid.brake_margin`` before the wall (``gap`` [m] from the robot's front, at
        ``speed_x`` [m/s])."""
        b, c = self.config.barrier, self.config
        to_wall = (gap - 1.5 * c.hybrid.brake_margin) / max(speed_x, 0.1)
        to_wall -= c.planner.step_duration + time_left
        budget = self.shift_start_s + b.shift_time_s - t - time_left
        available = min(to_wall, budget)
        if available <= 0.0:
            return b.max_lateral_speed
        return min(max(b.lateral_speed, remaining / available), b.max_lateral_speed)

    def report(self) -> dict:
        """Figures of the supervisor for the metrics (``rollwalk.outputs.finalize_metrics``)."""
        done = not math.isnan(self.shift_done_s)
        return {
            "obstacle_abort_reason": self.abort_reason or None,
            "obstacle_abort_gap_m": None if math.isnan(self.abort_gap) else self.abort_gap,
            "shift_start_s": None if math.isnan(self.shift_start_s) else self.shift_start_s,
            "shift_duration_s": self.shift_done_s - self.shift_start_s if done else None,
        }


class SidestepPastWall(parts.StepCommand):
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
    ``hybrid.sidestep_lead_s``). Each episode's swing wheel lands at an explicit lateral offset
    from where it lifted off (:attr:`PhaseInterval.landing_y_offset`, a general planner input).

    Never into the wall: in rolling DS, while the shift is not done, it brakes (the command
    ramps from the robot's speed to 0, :func:`parts.brake_command`) once the gap from the
    robot's front (the base's, or a wheel's, whichever is ahead) to the wall, less the travel of
    one more episode, is within :func:`parts.stopping_distance`; :meth:`report` gives the
    reason (``obstacle_abort_reason``).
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
        self.brake_since_s: float | None = None
        self.brake_from = 0.0
        self.abort_reason = ""
        self.abort_gap = math.nan

    def _episode_period(self) -> float:
        h = self.config.hybrid
        return h.weight_shift_duration + self.config.planner.step_duration + h.sidestep_rest_s

    def time_needed(self) -> float:
        """[s] the whole sidestep sequence, plus the lead."""
        h = self.config.hybrid
        pairs = math.ceil(abs(self.required_shift) / h.sidestep_step - 1e-9)
        return 2 * pairs * self._episode_period() + h.sidestep_lead_s

    def front_gap(self, state: RobotState) -> float:
        """[m] :func:`front_gap` to this supervisor's wall."""
        return front_gap(self.config, self.wall_x, state)

    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        cmd = super().command(t, state, gait)
        if self.brake_since_s is not None:
            return parts.brake_command(cmd, self.config, self.brake_since_s, self.brake_from, t)
        if t < self.config.command.start_s:
            return cmd
        h = self.config.hybrid
        wy = state.wheel_centre_position_world[:, 1]
        yl, yr = float(wy[0]), float(wy[1])
        if math.isnan(self.mid0):
            self.mid0, self.width0 = 0.5 * (yl + yr), yl - yr
        x = float(state.com_position_world[0])
        cur = gait.current
        if self.phase != "done" and cur.mode is LocomotionMode.ROLL and cur.phase is ContactPhase.DS:
            v_est = float(state.com_velocity_world[0])
            episode = h.weight_shift_duration + self.config.planner.step_duration
            gap = self.front_gap(state)
            if gap - max(v_est, 0.0) * episode <= parts.stopping_distance(self.config, v_est):
                done = abs(0.5 * (yl + yr) - self.mid0)
                self.brake_since_s, self.brake_from = t, max(min(float(cmd[0]), v_est), 0.0)
                self.abort_gap, self.phase = gap, "braking"
                self.abort_reason = (
                    f"braked at t = {t:.2f} s, {gap:.2f} m before the wall at {v_est:.2f} m/s: the sidestep "
                    f"had shifted {done:.2f} of {abs(self.required_shift):.2f} m (one more episode and the "
                    f"stopping distance {parts.stopping_distance(self.config, v_est):.2f} m do not fit)"
                )
                LOGGER.warning("cannot clear the wall: %s", self.abort_reason)
                return parts.brake_command(cmd, self.config, t, self.brake_from, t)
        # time to the wall at the commanded speed (the estimate swings while the LQR accelerates)
        v = max(float(cmd[0]), 0.1)
        if self.phase == "approach" and (self.wall_x - x) / v <= self.time_needed():
            self.phase = "shift"
            LOGGER.info("sidestep sequence starts at t = %.3f s, %.2f m before the wall", t, self.wall_x - x)
        if self.phase != "shift" or t < self._next_episode_s:
            return cmd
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

    def report(self) -> dict:
        """Figures of the supervisor for the metrics (``rollwalk.outputs.finalize_metrics``)."""
        return {
            "obstacle_abort_reason": self.abort_reason or None,
            "obstacle_abort_gap_m": None if math.isnan(self.abort_gap) else self.abort_gap,
            "sidestep_episodes": len(self.episodes),
        }


class HybridBarrier(Scenario):
    """Shift sideways past a wall across the path while rolling, without steering. The shift is
    overlap + the pelvis' half width from the robot's URDF (:func:`parts.base_half_width`) +
    ``hybrid.wall_margin`` (0.5 m by default). ``barrier.method = "gait"`` (default, the
    paper's): the continuous hybrid gait at ``barrier.lateral_speed`` (:class:`ShiftByGait`),
    judged also on the shift being done within ``criteria.max_shift_duration_s`` of the gait
    request; the wall at 5 m (the paper gives no distance). ``"single-steps"``
    (:class:`SidestepPastWall`) moves ≈ 0.03 m/s sideways and needs the wall ≈ 22 m away at
    1 m/s (``barrier.distance=22``)."""

    name = "hybrid-barrier"
    modes = ("roll", "step")
    summary = "step sideways past a high wall while rolling, no steering (Fig. 9)"
    duration_s = 7.0  # the default wall's; default_duration follows the wall

    def configure(self, c: ScenarioConfig) -> None:
        parts.hybrid_gait(c)
        c.command.speed = 1.0
        c.command.ramp_acceleration = 2.0  # as in rolling
        c.barrier.distance = 5.0
        c.criteria.max_abs_yaw_rad = 0.3

    @staticmethod
    def far_face(config: ScenarioConfig) -> float:
        return config.barrier.distance + config.barrier.thickness

    @staticmethod
    def required_shift(config: ScenarioConfig) -> float:
        """[m] signed lateral shift the supervisor aims at (negative: to the right)."""
        b, h = config.barrier, config.hybrid
        shift = b.overlap + parts.base_half_width(config.robot) + h.wall_margin
        return -shift if b.side == "left" else shift

    def default_duration(self, config: ScenarioConfig) -> float:
        passed = parts.command_time_to(config, self.far_face(config))
        return max(self.duration_s, ceil_to(passed + config.criteria.past_obstacle_s))

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        return parts.passage(config, self.far_face(config), "wall")

    def check(self, config: ScenarioConfig) -> None:
        super().check(config)
        overlap, half = config.barrier.overlap, parts.base_half_width(config.robot)
        if not overlap + half > 0:
            raise ConfigError(
                f"hybrid-barrier: barrier.overlap={overlap:g} m puts the wall's edge at |y| = "
                f"{-overlap:g} m, outside the robot (half width {half:.2f} m): there is nothing to step past"
            )

    def arena(self, config: ScenarioConfig) -> Terrain:
        b = config.barrier
        # The wall reaches ``overlap`` past the centre line from ``side``: the robot must step away.
        y0, y1 = parts.span(b.side, -b.overlap, b.width - b.overlap)
        wall = Box(
            "barrier",
            (b.distance + 0.5 * b.thickness, 0.5 * (y0 + y1), 0.5 * b.height),
            (b.thickness, y1 - y0, b.height),
        )
        return parts.ground(config, boxes=(wall,))

    def supervisor(self, config: ScenarioConfig) -> parts.Supervisor:
        if config.barrier.method == "gait":
            return ShiftByGait(config, config.barrier.distance, self.required_shift(config))
        return SidestepPastWall(config, config.barrier.distance, self.required_shift(config))

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        m, c = metrics, config
        reasons = super().judge(m, c)
        if m["obstacle_contacts"]:
            reasons.append(f"{m['obstacle_contacts']} contact(s) with the barrier")
        if m.get("obstacle_abort_reason"):  # it stopped before the wall: the one reason that matters
            return [f"stopped before the barrier: {m['obstacle_abort_reason']}", *reasons]
        if c.barrier.method == "gait":
            took = m.get("shift_duration_s")
            if took is None:
                reasons.append("the hybrid gait never completed the lateral shift")
            elif took > c.criteria.max_shift_duration_s:
                reasons.append(f"the shift took {took:.2f} s > {c.criteria.max_shift_duration_s:g} s")
        if m["max_abs_yaw_rad"] > c.criteria.max_abs_yaw_rad:
            reasons.append(f"|yaw| reached {m['max_abs_yaw_rad']:.2f} rad > {c.criteria.max_abs_yaw_rad} rad")
        need = c.barrier.overlap + parts.base_half_width(c.robot)
        if abs(m["lateral_shift"]) < need:
            reasons.append(f"lateral shift {m['lateral_shift']:.2f} m, the wall needs ≥ {need:.2f} m")
        return reasons + parts.past(m, self.far_face(c), "barrier")
