"""``stand``: balance on both wheels with a zero command; the CoM may not drift."""

from __future__ import annotations

from rollwalk.scenarios.base import Metrics, Scenario
from rollwalk.scenarios.scenario import ScenarioConfig


class Stand(Scenario):
    name = "stand"
    summary = "balance on both wheels with zero command (WBC, estimated state)"
    duration_s = 10.0

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        reasons = super().judge(metrics, config)
        if metrics["com_drift"] > config.criteria.max_com_drift:
            reasons.append(f"CoM drifted {metrics['com_drift']:.3f} m > {config.criteria.max_com_drift} m")
        return reasons
