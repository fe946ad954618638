"""Named scenarios: configuration dataclasses and pass criteria."""

from rollwalk.scenarios.library import SCENARIOS, get_scenario
from rollwalk.scenarios.scenario import Scenario, ScenarioConfig

__all__ = ["SCENARIOS", "Scenario", "ScenarioConfig", "get_scenario"]
