"""``rolling``: from rest to v* (1 m/s) on flat ground with the paper's weights (Fig. 6 top, 7)."""

from __future__ import annotations

import math

from rollwalk.scenarios import parts
from rollwalk.scenarios.base import Metrics, Scenario
from rollwalk.scenarios.scenario import ScenarioConfig


class Rolling(Scenario):
    """Judged on the rise time to 90 % of v* and the steady-state mean speed error; a run must
    last until the steady-state window (``command.start_s + criteria.steady_after_s``) has been
    open ``criteria.min_steady_window_s``."""

    name = "rolling"
    summary = "roll from rest to 1.0 m/s on flat ground, paper weights (Fig. 6 top, Fig. 7)"
    duration_s = 8.0

    def configure(self, config: ScenarioConfig) -> None:
        config.command.speed = 1.0
        config.command.start_s = 0.5
        # The paper's Fig. 7 is a step; here the command rises at 2 m/s^2 (1 m/s in 0.5 s). With a
        # true step the LQR saturates the wheel acceleration and PyBullet's wheels slip at
        # f_x/f_z ≈ 0.5; `--set command.ramp_acceleration=0` gives the step (it falls at 1.10 s in
        # MuJoCo as well: the paper's step is not reached yet).
        config.command.ramp_acceleration = 2.0

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        c = config.criteria
        steady = config.command.start_s + c.steady_after_s
        need = max(steady + c.min_steady_window_s, config.command.start_s + c.max_rise_time_s)
        return need, f"the steady-state window opens at {steady:g} s, for ≥ {c.min_steady_window_s:g} s"

    def check(self, config: ScenarioConfig) -> None:
        super().check(config)
        parts.moving_command(config)

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        reasons = super().judge(metrics, config)
        c = config.criteria
        rise = metrics["rise_time_s"]
        if not math.isfinite(rise) or rise > c.max_rise_time_s:
            reasons.append(f"rise time to {c.rise_fraction:.0%} of v* = {rise:.2f} s > {c.max_rise_time_s} s")
        if not metrics["speed_error"] <= c.max_speed_error:
            reasons.append(
                f"steady-state mean |speed error| {metrics['speed_error']:.3f} m/s > {c.max_speed_error} m/s"
            )
        return reasons
