"""``hybrid-obstacle``: roll at 4.5 m/s and step one wheel over a low box (Fig. 8)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rollwalk.scenarios import parts
from rollwalk.scenarios.base import Metrics, Scenario, ceil_to
from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.sim.terrain import Box

if TYPE_CHECKING:
    from rollwalk.sim.terrain import Terrain


class HybridObstacle(Scenario):
    """A 0.5 × 0.5 × 0.08 m box at ``obstacle.distance`` on ``obstacle.side``; the supervisor
    (:class:`parts.SwingOverInterval`) times one hybrid episode so that the blocked wheel is
    in the air over it. The speed kept after first reaching v* is judged against
    ``v* − criteria.speed_margin``; the default duration follows the command and the box
    distance (the nominal passage of the box plus ``criteria.past_obstacle_s``, at least 5 s)."""

    name = "hybrid-obstacle"
    modes = ("roll", "step")
    summary = "roll at 4.5 m/s, step one wheel over a 0.5×0.5×0.08 m box (Fig. 8)"
    duration_s = 5.0

    def configure(self, c: ScenarioConfig) -> None:
        parts.stepping_planner(c)
        c.command.speed = 4.5
        c.command.start_s = 0.3
        c.command.ramp_acceleration = 2.5  # a 4.5 m/s step from rest saturates the wheels (see docs)
        c.obstacle.distance = 12.0

    @staticmethod
    def far_face(config: ScenarioConfig) -> float:
        return config.obstacle.distance + config.obstacle.size_x

    def default_duration(self, config: ScenarioConfig) -> float:
        passed = parts.command_time_to(config, self.far_face(config))
        return max(self.duration_s, ceil_to(passed + config.criteria.past_obstacle_s))

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        return parts.passage(config, self.far_face(config), "box")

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
        o = config.obstacle
        return parts.SwingOverInterval(config, o.distance, o.distance + o.size_x, o.side, o.height)

    def min_speed(self, config: ScenarioConfig) -> float:
        """[m/s] the lowest speed allowed once v* is reached."""
        return config.command.speed - config.criteria.speed_margin

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        m = metrics
        reasons = super().judge(m, config)
        if m["obstacle_contacts"]:
            reasons.append(f"{m['obstacle_contacts']} contact(s) with the obstacle")
        if not m["steps"]:
            reasons.append("no step was taken (the hybrid episode was never scheduled)")
        low, floor = m["min_speed_after_reaching"], self.min_speed(config)
        if low is None:
            reasons.append(f"never reached {config.command.speed} m/s")
        elif low < floor:
            reasons.append(f"speed fell to {low:.2f} m/s < {floor:.2f} m/s (v* − margin) after reaching v*")
        if m["stance_wheel_lifted"]:
            reasons.append("the stance wheel left the ground during the hybrid episode")
        return reasons + parts.past(m, self.far_face(config), "obstacle")
