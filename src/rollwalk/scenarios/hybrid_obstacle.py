"""``hybrid-obstacle``: roll at 4.5 m/s and step one wheel over a low box (Fig. 8)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from rollwalk.robot.spec import load_spec
from rollwalk.scenarios import parts
from rollwalk.scenarios.base import Metrics, Scenario, ceil_to
from rollwalk.scenarios.hybrid_barrier import ShiftByGait
from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.sim.terrain import Box

if TYPE_CHECKING:
    from rollwalk.log import TickLog
    from rollwalk.sim.terrain import Terrain


class HybridObstacle(Scenario):
    """A 0.5 × 0.5 × 0.08 m box at ``obstacle.distance`` on ``obstacle.side``, passed by the
    method :meth:`method` picks (``obstacle.method``):

    * **over**: the supervisor (:class:`parts.SwingOverInterval`) times one hybrid episode so
      that the blocked wheel is in the air over the box, at the speed the robot has then (held
      through the episode);
    * **around** (``auto`` below ``hybrid.min_episode_speed``, where one swing over the box
      would hold point-foot single support too long: at 1.5 m/s 0.7 s, which fell in both
      simulators): the continuous hybrid gait shifts the robot sideways until the blocked wheel
      clears the box's inner edge (:meth:`around_shift`), as ``hybrid-barrier`` does
      (:class:`~rollwalk.scenarios.hybrid_barrier.ShiftByGait`, its ``barrier.lateral_speed``,
      ``max_lateral_speed`` and ``shift_time_s``), and rolls on past it.

    Either supervisor brakes to a stop before the box when it cannot pass it in time (the run
    then fails with ``obstacle_abort_reason``). The speed kept after last reaching v* is judged
    against ``v* − criteria.speed_margin``; the default duration follows the command and the
    layout (over: the supervisor rehearsed on the nominal command kinematics,
    :func:`parts.rehearse`: the passage of the box and the return to v*; around: the passage at
    v*; plus ``criteria.past_obstacle_s``, at least 5 s)."""

    name = "hybrid-obstacle"
    modes = ("roll", "step")
    summary = "roll at 4.5 m/s, step one wheel over a 0.5×0.5×0.08 m box (Fig. 8)"
    duration_s = 5.0

    def configure(self, c: ScenarioConfig) -> None:
        parts.single_episodes(c)
        c.command.speed = 4.5
        c.command.start_s = 0.3
        c.command.ramp_acceleration = 2.5  # a 4.5 m/s step from rest saturates the wheels (see docs)
        c.obstacle.distance = 12.0

    @staticmethod
    def far_face(config: ScenarioConfig) -> float:
        return config.obstacle.distance + config.obstacle.size_x

    @staticmethod
    def method(config: ScenarioConfig) -> str:
        """``"over"`` or ``"around"``: ``obstacle.method``, or for ``"auto"`` over when one
        hybrid episode can pass the box at v* (v* ≥ ``hybrid.min_episode_speed`` and the swing
        within ``hybrid.max_swing_duration``), else around."""
        o = config.obstacle
        if o.method != "auto":
            return o.method
        v = config.command.speed
        if v < config.hybrid.min_episode_speed:
            return "around"
        return "over" if math.isfinite(HybridObstacle._over(config).swing_duration(v)) else "around"

    @staticmethod
    def _over(config: ScenarioConfig) -> parts.SwingOverInterval:
        """The "over" supervisor: one hybrid episode with the blocked wheel in the air over the box."""
        o = config.obstacle
        x_end = o.distance + o.size_x
        return parts.SwingOverInterval(config, o.distance, x_end, o.side, o.height, what="box")

    @staticmethod
    def around_shift(config: ScenarioConfig) -> float:
        """[m] signed lateral shift of "around" (negative: to the right): away from the box's
        side until the blocked wheel is ``hybrid.wall_margin`` clear of its inner edge (half the
        wheel distance ``planner.clearance`` plus half the robot's tyre width, less
        ``obstacle.inner_edge_y``)."""
        o = config.obstacle
        tyre = load_spec(config.robot).wheel_width
        shift = 0.5 * config.planner.clearance + 0.5 * tyre + config.hybrid.wall_margin - o.inner_edge_y
        return -shift if o.side == "left" else shift

    def default_duration(self, config: ScenarioConfig) -> float:
        parts.validate_before_rehearsal(config, self.duration_s)
        if self.method(config) == "around":
            passed = parts.command_time_to(config, self.far_face(config))
            return max(self.duration_s, ceil_to(passed + config.criteria.past_obstacle_s))
        return parts.rehearsed_duration(
            config, self.supervisor(config), self.far_face(config), self.duration_s
        )

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        if self.method(config) == "around":
            return parts.passage(config, self.far_face(config), "box")
        return parts.rehearsed_passage(config, self.supervisor(config), self.far_face(config), "box")

    def check(self, config: ScenarioConfig) -> None:
        super().check(config)
        o = config.obstacle
        parts.across_wheel_path(config, o.inner_edge_y, o.inner_edge_y + o.size_y, o.side, "box (obstacle.*)")

    def arena(self, config: ScenarioConfig) -> Terrain:
        o = config.obstacle
        y0, y1 = parts.span(o.side, o.inner_edge_y, o.inner_edge_y + o.size_y)
        box = Box(
            "obstacle",
            (o.distance + 0.5 * o.size_x, 0.5 * (y0 + y1), 0.5 * o.height),
            (o.size_x, o.size_y, o.height),
        )
        return parts.ground(config, boxes=(box,))

    def supervisor(self, config: ScenarioConfig) -> parts.Supervisor:
        if self.method(config) == "around":
            return ShiftByGait(config, config.obstacle.distance, self.around_shift(config), what="box")
        return self._over(config)

    def min_speed(self, config: ScenarioConfig) -> float:
        """[m/s] the lowest speed allowed once v* is reached (after the episode, if it was held)."""
        return config.command.speed - config.criteria.speed_margin

    def figures(self, config: ScenarioConfig, log: TickLog) -> Metrics:
        """``obstacle_gap_min``: the least x gap [m] from the blocked wheel's front to the box's
        near face while that wheel was on the ground before the box (its lift-off margin, or
        where it stopped; negative: it rolled into the box); NaN when it went around."""
        o = config.obstacle
        if self.method(config) == "around":
            return {
                "obstacle_method": "around",
                "obstacle_gap_min": math.nan,
                "final_speed": float(log["com_velocity_true"][-1, 0]),
            }
        wheel = 0 if o.side == "left" else 1
        x = log["wheel_centre_true"][:, wheel, 0]
        front = x + config.planner.wheel_radius
        rolling = (x < o.distance) & (log["wheel_ground_contact"][:, wheel] > 0.5)
        gap = float(o.distance - front[rolling].max()) if rolling.any() else math.nan
        final_speed = float(log["com_velocity_true"][-1, 0])
        return {"obstacle_method": "over", "obstacle_gap_min": gap, "final_speed": final_speed}

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        m = metrics
        reasons = super().judge(m, config)
        if m["obstacle_contacts"]:
            reasons.append(f"{m['obstacle_contacts']} contact(s) with the obstacle")
        if m.get("obstacle_abort_reason"):  # it stopped before the box: the one reason that matters
            return [f"stopped before the box: {m['obstacle_abort_reason']}", *reasons]
        if not m["steps"]:
            reasons.append("no step was taken (the hybrid episode was never scheduled)")
        if self.method(config) == "around" and m.get("shift_duration_s") is None:
            reasons.append("the hybrid gait never completed the lateral shift past the box")
        low, floor = m["min_speed_after_reaching"], self.min_speed(config)
        if low is None:
            reasons.append(f"never reached {config.command.speed} m/s")
        elif low < floor:
            reasons.append(f"speed fell to {low:.2f} m/s < {floor:.2f} m/s (v* − margin) after reaching v*")
        if m["stance_wheel_lifted"]:
            reasons.append("the stance wheel left the ground during the hybrid episode")
        return reasons + parts.past(m, self.far_face(config), "obstacle")
