"""``hybrid-trench``: one wheel steps over a trench across its path while the other rolls on."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from rollwalk.metrics import count_events
from rollwalk.scenarios import parts
from rollwalk.scenarios.base import Metrics, Scenario
from rollwalk.scenarios.scenario import ScenarioConfig
from rollwalk.sim.terrain import Trench

if TYPE_CHECKING:
    from rollwalk.log import TickLog
    from rollwalk.sim.terrain import Terrain


class HybridTrench(Scenario):
    """A trench ``trench.width`` wide and ``trench.depth`` deep at ``trench.distance`` across
    the path of the wheel on ``trench.side``; the same supervisor as the box
    (:class:`parts.SwingOverInterval`, as a gap: only the wheel centre must be lifted). Its own
    figure: ``trench_drops``, how often a wheel centre was over the trench and below the rim."""

    name = "hybrid-trench"
    modes = ("roll", "step")
    summary = "one wheel steps over a trench while the other rolls on"
    duration_s = 5.0

    def configure(self, c: ScenarioConfig) -> None:
        parts.single_episodes(c)
        c.command.speed = 2.0
        c.command.start_s = 0.3
        c.command.ramp_acceleration = 2.5  # a 2 m/s step from rest saturates the wheels
        c.trench.distance = 5.0
        c.trench.width = 0.3

    @staticmethod
    def far_edge(config: ScenarioConfig) -> float:
        return config.trench.distance + config.trench.width

    def default_duration(self, config: ScenarioConfig) -> float:
        parts.validate_before_rehearsal(config, self.duration_s)
        return parts.rehearsed_duration(
            config, self.supervisor(config), self.far_edge(config), self.duration_s
        )

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        return parts.rehearsed_passage(config, self.supervisor(config), self.far_edge(config), "trench")

    def check(self, config: ScenarioConfig) -> None:
        super().check(config)
        tr = config.trench
        parts.across_wheel_path(
            config, tr.inner_edge_y, tr.inner_edge_y + tr.lateral_extent, tr.side, "trench (trench.*)"
        )

    def arena(self, config: ScenarioConfig) -> Terrain:
        tr = config.trench
        y0, y1 = parts.span(tr.side, tr.inner_edge_y, tr.inner_edge_y + tr.lateral_extent)
        return parts.ground(config, trench=Trench(tr.distance, tr.width, tr.depth, y0, y1))

    def supervisor(self, config: ScenarioConfig) -> parts.Supervisor:
        tr = config.trench
        return parts.SwingOverInterval(
            config, tr.distance, tr.distance + tr.width, tr.side, 0.0, gap=True, what="trench"
        )

    def figures(self, config: ScenarioConfig, log: TickLog) -> Metrics:
        wheels = log["wheel_centre_true"]
        tr = config.trench
        over = (wheels[..., 0] > tr.distance) & (wheels[..., 0] < tr.distance + tr.width)
        low = wheels[..., 2] < config.planner.wheel_radius - 0.02
        return {"trench_drops": count_events(np.any(over & low, axis=1))}

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        m = metrics
        reasons = super().judge(m, config)
        if m["trench_drops"]:
            reasons.append(f"a wheel dropped into the trench ({m['trench_drops']} time(s))")
        if m.get("obstacle_abort_reason"):
            return [f"stopped before the trench: {m['obstacle_abort_reason']}", *reasons]
        if not m["steps"]:
            reasons.append("no step was taken (the hybrid episode was never scheduled)")
        return reasons + parts.past(m, self.far_edge(config), "trench")
