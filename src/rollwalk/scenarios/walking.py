"""``walking``: walk on locked wheels (point feet) at a commanded velocity, LIPMs in x and y (Fig. 10)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from rollwalk.metrics import heading_error, heading_frame_mean_velocity
from rollwalk.planning.gait import GaitEvent, GaitStateMachine
from rollwalk.robot.state import RobotState
from rollwalk.scenarios.base import Metrics, Scenario
from rollwalk.scenarios.parts import StepCommand, Supervisor
from rollwalk.scenarios.scenario import ScenarioConfig

if TYPE_CHECKING:
    from rollwalk.log import TickLog


class WalkCommand(StepCommand):
    """Switch to walking (wheels locked) at ``command.start_s`` and walk at the commanded
    velocity [v_x*, v_y*] (0: in place). With ``command.hold_position_gain`` k > 0 the command
    also pulls the CoM onto the commanded path: ``v* − k (c_xy − p*)`` with ``p*`` the walk's
    start plus the integral of the command, each axis of the correction clipped to
    ``±command.hold_max_speed``. The footstep MPC (eq. 12) regulates velocity only; without
    this outer loop the position random-walks with every foothold error
    (tests/planning/test_walking.py), and a hold on the start point alone fights the command."""

    def __init__(self, config: ScenarioConfig) -> None:
        super().__init__(config)
        self._started = False
        self._path_xy = np.zeros(2)  # p* [m]: where the command says the CoM should be
        self._last_t = 0.0
        self._hold = np.zeros(2)
        self._out3 = np.zeros(3)

    def command(self, t: float, state: RobotState, gait: GaitStateMachine) -> np.ndarray:
        c = self.config.command
        base = super().command(t, state, gait)
        if not self._started and t >= c.start_s:
            gait.process_event(GaitEvent.WALK, t)
            self._started = True
            self._path_xy[:] = state.com_position_world[:2]
        elif self._started:
            self._path_xy += base[:2] * (t - self._last_t)
        self._last_t = t
        # the hold is in world axes: not while turning (the command is in the heading frame)
        if not self._started or c.hold_position_gain <= 0.0 or c.yaw_rate != 0.0:
            return base
        hold = self._hold
        np.subtract(state.com_position_world[:2], self._path_xy, out=hold)
        hold *= -c.hold_position_gain
        np.clip(hold, -c.hold_max_speed, c.hold_max_speed, out=hold)
        hold[:] += base[:2]
        out = self._out3
        out[:2] = hold
        out[2] = base[2]
        return out


class Walking(Scenario):
    """Walking on point feet at the commanded velocity ``[command.speed,
    command.lateral_speed]`` (0: in place; ``--yaw-rate`` turns the heading frame). Judged
    from the log: no fall, ≥ ``criteria.min_steps`` steps, the mean CoM velocity over the
    second half of the run within ``criteria.max_speed_error`` (forward) and
    ``criteria.max_lateral_speed_error`` (lateral) of the command in the commanded heading
    frame, the heading (``max_heading_error_rad`` ≤ ``criteria.max_abs_yaw_rad`` and the mean
    of yaw − ψ* over the second half within ``criteria.max_mean_heading_error_rad``), and the
    wheels locked (``criteria.max_wheel_rotation_rad``). ``walk_path_drift`` is reported, not
    judged.

    The gains and weights of walking in place come from a random search over 21 planner and
    WBC settings (docs/architecture.md, "Walking"): steps of 0.365 s, a soft base-orientation
    task (weight 0.3 against the CoM's 7.8), low CoM-feedback gains (26 1/s², 3.35 1/s). Two
    mechanisms make a velocity command work (each measured by ablation, docs/architecture.md,
    "Walking with a velocity command"): single support planned from the ALIP state
    (``planner.stepping_model = "alip"``: the CoM velocity alone over-predicts the end-of-step
    lateral velocity by ≈ 0.19 m/s for this leg-heavy robot), and the yaw-momentum task in
    single support (:class:`rollwalk.wbc.tasks.YawMomentumTask`, weight 300, heading gain
    1 1/s: without it a forward swing leg's yaw momentum swung the heading ±0.3–0.6 rad a
    step)."""

    name = "walking"
    modes = ("roll", "step")
    summary = "walk on locked wheels at v* (0: in place), under-actuated LIPM in x and y (Fig. 10)"
    duration_s = 9.0

    def configure(self, c: ScenarioConfig) -> None:
        c.planner = replace(
            c.planner,
            step_duration=0.365,
            lift_height=0.044,
            clearance=0.245,
            d_min=0.08,
            touchdown_depth=0.007,
            swing_retarget_cutoff=0.265,
            swing_rise_fraction=0.395,
            stepping_model="alip",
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
            yaw_momentum_heading_gain=1.0,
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
            yaw_momentum=300.0,
        )
        c.wbc.single_support_levels.update(yaw_momentum=1)
        c.command.start_s = 0.5
        c.command.hold_position_gain = 0.68
        c.criteria.min_steps = 20
        c.criteria.max_speed_error = 0.05
        c.criteria.max_lateral_speed_error = 0.05
        c.criteria.max_abs_yaw_rad = 0.5
        c.criteria.max_mean_heading_error_rad = 0.1

    def supervisor(self, config: ScenarioConfig) -> Supervisor:
        return WalkCommand(config)

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        p, n = config.planner, config.criteria.min_steps
        need = config.command.start_s + p.weight_shift_duration + n * p.step_duration
        return need, f"{n} steps of {p.step_duration:g} s after the weight shift"

    def figures(self, config: ScenarioConfig, log: TickLog) -> Metrics:
        """``walk_path_drift`` [m]: the largest distance of the CoM (xy) from the commanded path,
        its position when the walk starts plus the integral of the nominal command (in place:
        the distance from the start); over the second half of the run (NaN when the log is too
        short): ``walk_mean_velocity`` [m/s] (forward, lateral), the true CoM's mean velocity in
        the commanded heading frame (:func:`rollwalk.metrics.heading_frame_mean_velocity`), and
        ``walk_mean_heading_error_rad`` [rad], the mean of yaw − ψ* (each step swings the yaw
        to and fro: the mean says whether the heading follows the command)."""
        t = log["time"].ravel()
        com = log["com_position_true"][:, :2]
        nominal = StepCommand(config)
        v_nominal = np.array([nominal.command(float(x), None, None)[:2] for x in t])
        dt = np.diff(t, prepend=t[0])
        path = com[0] + np.cumsum(v_nominal * dt[:, None], axis=0)
        window = t >= 0.5 * config.duration_s
        if np.count_nonzero(window) < 2:
            mean_velocity, mean_heading = [float("nan"), float("nan")], float("nan")
        else:
            mean_velocity = list(heading_frame_mean_velocity(log, window))
            mean_heading = float(np.mean(heading_error(log)[window]))
        return {
            "walk_path_drift": float(np.linalg.norm(com - path, axis=1).max()),
            "walk_mean_velocity": mean_velocity,
            "walk_mean_heading_error_rad": mean_heading,
        }

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        reasons = super().judge(metrics, config)
        c = config.criteria
        if metrics["steps"] < c.min_steps:
            reasons.append(f"{metrics['steps']} steps < {c.min_steps}")
        command = (config.command.speed, config.command.lateral_speed)
        limits = (c.max_speed_error, c.max_lateral_speed_error)
        velocity = metrics.get("walk_mean_velocity", (float("nan"), float("nan")))
        for axis, v, target, limit in zip(("forward", "lateral"), velocity, command, limits, strict=True):
            if not abs(v - target) <= limit:
                reasons.append(
                    f"mean {axis} CoM velocity over the second half {v:.3f} m/s, not within {limit} "
                    f"of {target:g} m/s"
                )
        heading = metrics.get("max_heading_error_rad", float("nan"))  # |yaw − ψ*|; ψ* = 0 without ω*
        if not heading <= c.max_abs_yaw_rad:
            reasons.append(f"yawed {heading:.2f} rad off the commanded heading > {c.max_abs_yaw_rad} rad")
        mean_heading = metrics.get("walk_mean_heading_error_rad", float("nan"))
        if not abs(mean_heading) <= c.max_mean_heading_error_rad:
            reasons.append(
                f"mean heading error over the second half {mean_heading:+.2f} rad, not within "
                f"{c.max_mean_heading_error_rad} rad"
            )
        if metrics["max_wheel_rotation_rad"] > c.max_wheel_rotation_rad:
            reasons.append(
                f"a wheel turned {metrics['max_wheel_rotation_rad']:.2f} rad > "
                f"{c.max_wheel_rotation_rad} rad (wheels must stay locked)"
            )
        return reasons
