"""``stand``: balance on both wheels with a zero command; the CoM may not drift."""

from __future__ import annotations

import math

from rollwalk.scenarios.base import Metrics, Scenario
from rollwalk.scenarios.scenario import ScenarioConfig


class Stand(Scenario):
    name = "stand"
    summary = "balance on both wheels with zero command (WBC, estimated state)"
    duration_s = 10.0

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        # an unbalanced robot falls away from upright as e^{t/τ}, τ = sqrt(z_c/g) ≈ 0.23 s: a
        # run shorter than a few τ would pass whether or not the controller balances
        tau = math.sqrt(config.planner.com_height / config.planner.gravity)
        return 4.0 * tau, f"a fall from upright takes a few τ = sqrt(z_c/g) = {tau:.2f} s to show"

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        reasons = super().judge(metrics, config)
        if metrics["com_drift"] > config.criteria.max_com_drift:
            reasons.append(f"CoM drifted {metrics['com_drift']:.3f} m > {config.criteria.max_com_drift} m")
        return reasons
