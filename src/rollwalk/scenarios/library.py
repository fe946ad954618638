"""The named scenarios (DESIGN.md section 7) with their pass criteria, computed from metrics."""

from __future__ import annotations

import math
from typing import Any

from rollwalk.errors import ScenarioError
from rollwalk.scenarios.scenario import Scenario, ScenarioConfig

Metrics = dict[str, Any]


def _no_fall(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = []
    if m["fell"]:
        reasons.append(f"fell at t = {m['fall_time_s']:.2f} s ({m['fall_reason']})")
    if m["non_wheel_contacts"]:
        reasons.append(f"{m['non_wheel_contacts']} non-wheel contact(s) with the ground")
    return reasons


# ---------------------------------------------------------------------------------------- stand
def _stand_defaults() -> ScenarioConfig:
    return ScenarioConfig(scenario="stand", duration_s=10.0)


def _stand_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    if m["com_drift"] > c.criteria.max_com_drift:
        reasons.append(f"CoM drifted {m['com_drift']:.3f} m > {c.criteria.max_com_drift} m")
    return reasons


# -------------------------------------------------------------------------------------- rolling
def _rolling_defaults() -> ScenarioConfig:
    c = ScenarioConfig(scenario="rolling", duration_s=8.0)
    c.command.speed = 1.0
    c.command.start_s = 0.5
    return c


def _rolling_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    rise = m["rise_time_s"]
    if not math.isfinite(rise) or rise > c.criteria.max_rise_time_s:
        reasons.append(f"rise time to {c.criteria.rise_fraction:.0%} of v* = {rise:.2f} s > "
                       f"{c.criteria.max_rise_time_s} s")
    if m["speed_error"] > c.criteria.max_speed_error:
        reasons.append(f"steady-state mean |speed error| {m['speed_error']:.3f} m/s > {c.criteria.max_speed_error} m/s")
    return reasons


def _rolling_terrain_defaults() -> ScenarioConfig:
    c = _rolling_defaults()
    c.scenario = "rolling-terrain"
    c.duration_s = 10.0
    c.terrain.kind = "perlin"
    c.terrain.max_height = 0.08
    c.criteria.min_mean_speed_fraction = 0.9
    c.criteria.steady_after_s = 2.0
    return c


def _rolling_terrain_judge(m: Metrics, c: ScenarioConfig) -> list[str]:
    reasons = _no_fall(m, c)
    need = c.criteria.min_mean_speed_fraction * c.command.speed
    if m["mean_speed"] < need:
        reasons.append(f"mean speed {m['mean_speed']:.3f} m/s < {need:.3f} m/s")
    return reasons


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("stand", "balance on both wheels with zero command (WBC, estimated state)",
                 _stand_defaults, _stand_judge),
        Scenario("rolling", "roll from rest to 1.0 m/s on flat ground, paper weights (Fig. 6 top, Fig. 7)",
                 _rolling_defaults, _rolling_judge),
        Scenario("rolling-terrain", "roll at 1.0 m/s over blind Perlin terrain up to 0.08 m (Fig. 6 bottom)",
                 _rolling_terrain_defaults, _rolling_terrain_judge),
    )
}


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; raises ScenarioError listing the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ScenarioError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}") from None
