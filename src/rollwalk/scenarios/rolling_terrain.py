"""``rolling-terrain``: roll at v* over a Perlin heightfield the robot does not see (Fig. 6 bottom)."""

from __future__ import annotations

from rollwalk.scenarios import parts
from rollwalk.scenarios.base import Metrics, Scenario
from rollwalk.scenarios.rolling import Rolling
from rollwalk.scenarios.scenario import ScenarioConfig


class RollingTerrain(Scenario):
    """Judged on the mean speed over the steady-state window (≥ ``min_mean_speed_fraction`` v*)."""

    name = "rolling-terrain"
    summary = "roll at 1.0 m/s over blind Perlin terrain up to 0.08 m (Fig. 6 bottom)"
    duration_s = 10.0

    def configure(self, config: ScenarioConfig) -> None:
        Rolling().configure(config)
        config.terrain.kind = "perlin"
        config.terrain.max_height = 0.08
        config.criteria.min_mean_speed_fraction = 0.9
        config.criteria.steady_after_s = 2.0

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        c = config.criteria
        steady = config.command.start_s + c.steady_after_s
        return steady + c.min_steady_window_s, (
            f"the steady-state window opens at {steady:g} s and must last {c.min_steady_window_s:g} s"
        )

    def check(self, config: ScenarioConfig) -> None:
        super().check(config)
        parts.moving_command(config)

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        reasons = super().judge(metrics, config)
        need = config.criteria.min_mean_speed_fraction * config.command.speed
        if not metrics["mean_speed"] >= need:
            reasons.append(f"mean speed {metrics['mean_speed']:.3f} m/s < {need:.3f} m/s")
        return reasons
