"""``hybrid-barrier``: step sideways past a high wall while rolling, without steering (Fig. 9).

The scenario's own supervisor (:class:`SidestepPastWall`) shifts the robot sideways by single
hybrid steps, each landing at a lateral offset from its lift-off (the planner's general
``PhaseInterval.landing_y_offset`` input, :func:`plan_sidestep_episode`), separated by rolling
double support.
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

import numpy as np

from rollwalk.errors import ConfigError
from rollwalk.planning.gait import GaitStateMachine, HybridWindow, PhaseInterval, Side
from rollwalk.references import ContactPhase, LocomotionMode
from rollwalk.robot.state import RobotState
from rollwalk.scenarios import parts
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
        """[m] from the robot's front (the base's or a wheel's, whichever is ahead) to the wall."""
        base = float(state.base_position_world[0]) + parts.base_half_length(self.config.robot)
        wheels = float(np.max(state.wheel_centre_position_world[:, 0])) + self.config.planner.wheel_radius
        return self.wall_x - max(base, wheels)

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
    """Sidestep by single hybrid steps separated by rolling DS (:class:`SidestepPastWall`): about
    0.03 m/s sideways, so the 0.5 m shift (overlap + the pelvis' half width from the robot's
    URDF, :func:`parts.base_half_width`, + ``hybrid.wall_margin``) takes ≈ 18 s at
    1 m/s. The paper gives no wall distance; ours (22 m) is chosen so that the sequence fits
    before the wall, not from the paper. Continuous hybrid stepping with a lateral command
    (a faster shift) falls after a few steps in this WBC (docs/architecture.md, "Known limits")."""

    name = "hybrid-barrier"
    modes = ("roll", "step")
    summary = "step sideways past a high wall while rolling, no steering (Fig. 9)"
    duration_s = 26.0

    def configure(self, c: ScenarioConfig) -> None:
        parts.stepping_planner(c)
        c.command.speed = 1.0
        c.command.ramp_acceleration = 2.0  # as in rolling
        c.barrier.distance = 22.0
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
        return SidestepPastWall(config, config.barrier.distance, self.required_shift(config))

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        m, c = metrics, config
        reasons = super().judge(m, c)
        if m["obstacle_contacts"]:
            reasons.append(f"{m['obstacle_contacts']} contact(s) with the barrier")
        if m.get("obstacle_abort_reason"):  # it stopped before the wall: the one reason that matters
            return [f"stopped before the barrier: {m['obstacle_abort_reason']}", *reasons]
        if m["max_abs_yaw_rad"] > c.criteria.max_abs_yaw_rad:
            reasons.append(f"|yaw| reached {m['max_abs_yaw_rad']:.2f} rad > {c.criteria.max_abs_yaw_rad} rad")
        need = c.barrier.overlap + parts.base_half_width(c.robot)
        if abs(m["lateral_shift"]) < need:
            reasons.append(f"lateral shift {m['lateral_shift']:.2f} m, the wall needs ≥ {need:.2f} m")
        return reasons + parts.past(m, self.far_face(c), "barrier")
