"""``steering``: roll through an S-curve of yaw-rate commands, stop, and turn in place.

The paper leaves steering as future work; rollwalk plans in the robot's heading frame
(:mod:`rollwalk.planning.heading`). The command, from ``command.start_s``: the forward speed
ramps (``command.ramp_acceleration``) to ``command.speed`` (1.5 m/s); then segments of
``steering.segment_s`` each: yaw rate 0, ``+command.yaw_rate`` (0.5 rad/s),
``−command.yaw_rate``, 0; the speed ramps down to 0 and a segment at rest; then a segment turning
in place at ``steering.turn_in_place_rate`` (1 rad/s).

Judged per segment from ``steering.settle_s`` (1 s) into it, on the true state: the RMS yaw-rate
error ≤ ``criteria.max_yaw_rate_error`` (0.05 rad/s) and the mean |forward speed − command| ≤
``criteria.max_speed_error`` (0.05 m/s), in the heading frame; no fall.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rollwalk.errors import ConfigError
from rollwalk.log import TickLog
from rollwalk.metrics import heading_frame_velocity, yaw_rate
from rollwalk.planning.gait import GaitStateMachine
from rollwalk.robot.state import RobotState
from rollwalk.scenarios.base import Metrics, Scenario
from rollwalk.scenarios.scenario import ScenarioConfig


class Segment(NamedTuple):
    name: str
    start_s: float  # [s] the command reaches this segment's values (after any speed ramp)
    end_s: float  # [s]
    speed: float  # [m/s] forward command
    yaw_rate: float  # [rad/s]


def segments(config: ScenarioConfig) -> list[Segment]:
    """The command's segments, in order (module docstring)."""
    c, st = config.command, config.steering
    ramp = abs(c.speed) / c.ramp_acceleration if c.ramp_acceleration > 0 else 0.0
    T, w = st.segment_s, c.yaw_rate
    t = c.start_s + ramp
    out = []
    for name, rate in (("straight", 0.0), ("left", w), ("right", -w), ("straight again", 0.0)):
        out.append(Segment(name, t, t + T, c.speed, rate))
        t += T
    t += ramp  # the speed ramps down
    out.append(Segment("stop", t, t + T, 0.0, 0.0))
    t += T
    out.append(Segment("turn in place", t, t + T, 0.0, st.turn_in_place_rate))
    return out


class SteeringProfile:
    """[v_x*, 0, ω*]: the forward speed piecewise linear (ramps at ``command.ramp_acceleration``
    between the segments' speeds), the yaw rate the segment's (0 between segments)."""

    def __init__(self, config: ScenarioConfig) -> None:
        self.segments = segments(config)
        times, speeds = [config.command.start_s], [0.0]
        for seg in self.segments:
            times += [seg.start_s, seg.end_s]
            speeds += [seg.speed, seg.speed]
        self._times, self._speeds = np.array(times), np.array(speeds)
        self._out = np.zeros(3)

    def command(self, t: float, state: RobotState | None, gait: GaitStateMachine | None) -> np.ndarray:
        out = self._out
        out[0] = np.interp(t, self._times, self._speeds)
        out[2] = next((s.yaw_rate for s in self.segments if s.start_s <= t < s.end_s), 0.0)
        return out


class Steering(Scenario):
    """Judged per segment (module docstring); the figures give each segment's errors."""

    name = "steering"
    summary = "roll at 1.5 m/s through a 0 → +0.5 → −0.5 → 0 rad/s S-curve, stop, turn in place at 1 rad/s"

    def configure(self, config: ScenarioConfig) -> None:
        config.command.speed = 1.5
        config.command.yaw_rate = 0.5
        config.command.start_s = 0.5
        config.command.ramp_acceleration = 2.0
        config.criteria.max_speed_error = 0.05

    def default_duration(self, config: ScenarioConfig) -> float:
        return round(segments(config)[-1].end_s + 0.5, 3)

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        return segments(config)[-1].end_s, "the last segment (turning in place) must end"

    def check(self, config: ScenarioConfig) -> None:
        super().check(config)
        if not config.command.ramp_acceleration > 0:
            raise ConfigError(
                "steering: command.ramp_acceleration must be > 0 (the speed ramps between segments)"
            )
        if not config.steering.settle_s < config.steering.segment_s:
            raise ConfigError(
                "steering: steering.settle_s must be shorter than steering.segment_s (nothing judged)"
            )
        if abs(config.steering.turn_in_place_rate) > config.planner.yaw_rate_max:
            raise ConfigError(
                f"steering.turn_in_place_rate={config.steering.turn_in_place_rate} rad/s is out of range; "
                f"allowed |ω| ≤ planner.yaw_rate_max = {config.planner.yaw_rate_max} rad/s"
            )

    def supervisor(self, config: ScenarioConfig) -> SteeringProfile:
        return SteeringProfile(config)

    def figures(self, config: ScenarioConfig, log: TickLog) -> Metrics:
        t = log["time"].ravel()
        rate = yaw_rate(log)
        forward = heading_frame_velocity(log)[:, 0]
        settle = config.steering.settle_s
        rows = []
        for seg in segments(config):
            window = (t >= seg.start_s + settle) & (t < seg.end_s)
            if np.count_nonzero(window) < 2:
                rows.append({"name": seg.name, "judged": False})
                continue
            rows.append(
                {
                    "name": seg.name,
                    "judged": True,
                    "command_speed": seg.speed,
                    "command_yaw_rate": seg.yaw_rate,
                    "mean_yaw_rate": float(np.mean(rate[window])),
                    "yaw_rate_rms_error": float(np.sqrt(np.mean((rate[window] - seg.yaw_rate) ** 2))),
                    "mean_speed": float(np.mean(forward[window])),
                    "speed_error": float(np.mean(np.abs(forward[window] - seg.speed))),
                }
            )
        judged = [r for r in rows if r["judged"]]
        return {
            "steering_segments": rows,
            "steering_max_yaw_rate_error": max(
                (r["yaw_rate_rms_error"] for r in judged), default=float("nan")
            ),
            "steering_max_speed_error": max((r["speed_error"] for r in judged), default=float("nan")),
        }

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        reasons = super().judge(metrics, config)
        c = config.criteria
        for r in metrics.get("steering_segments", []):
            if not r["judged"]:
                continue
            if not r["yaw_rate_rms_error"] <= c.max_yaw_rate_error:
                reasons.append(
                    f"{r['name']}: RMS yaw-rate error {r['yaw_rate_rms_error']:.3f} rad/s > "
                    f"{c.max_yaw_rate_error} rad/s"
                )
            if not r["speed_error"] <= c.max_speed_error:
                reasons.append(
                    f"{r['name']}: mean |speed error| {r['speed_error']:.3f} m/s > {c.max_speed_error} m/s"
                )
        return reasons
