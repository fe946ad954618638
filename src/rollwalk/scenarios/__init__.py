"""Named scenarios: one object per scenario, one file each, and the registry that names them.

``get_scenario(name)`` and :data:`SCENARIOS` (name → scenario object, in ``rollwalk list``
order) serve the CLI (``list``, ``run``, ``diagnose``, ``tune``, ``bench``) and the runner;
:func:`register` adds a scenario defined anywhere (examples/custom_scenario.py).
"""

from __future__ import annotations

from rollwalk.errors import ScenarioError
from rollwalk.scenarios.base import Scenario
from rollwalk.scenarios.scenario import ScenarioConfig

SCENARIOS: dict[str, Scenario] = {}


def register(scenario: Scenario, *, replace: bool = False) -> Scenario:
    """Add ``scenario`` (an instance of a :class:`Scenario` subclass) under its ``name``;
    returns it. A name already taken raises ScenarioError unless ``replace``."""
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"register() takes a Scenario instance, got {scenario!r}")
    name = scenario.name
    if not name or any(ch.isspace() for ch in name):
        raise ScenarioError(f"a scenario needs a name without spaces, got {name!r}")
    if name in SCENARIOS and not replace:
        raise ScenarioError(f"a scenario called {name!r} is already registered")
    SCENARIOS[name] = scenario
    return scenario


def get_scenario(name: str) -> Scenario:
    """The scenario called ``name``; raises ScenarioError listing the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ScenarioError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIOS)}") from None


def _register_builtin() -> None:
    from rollwalk.scenarios.hybrid_barrier import HybridBarrier
    from rollwalk.scenarios.hybrid_obstacle import HybridObstacle
    from rollwalk.scenarios.hybrid_trench import HybridTrench
    from rollwalk.scenarios.hybrid_walk import HybridWalk
    from rollwalk.scenarios.rolling import Rolling
    from rollwalk.scenarios.rolling_terrain import RollingTerrain
    from rollwalk.scenarios.stand import Stand
    from rollwalk.scenarios.steering import Steering
    from rollwalk.scenarios.walking import Walking

    for cls in (
        Stand,
        Rolling,
        RollingTerrain,
        Walking,
        HybridObstacle,
        HybridBarrier,
        HybridTrench,
        HybridWalk,
        Steering,
    ):
        register(cls())


_register_builtin()

__all__ = ["SCENARIOS", "Scenario", "ScenarioConfig", "get_scenario", "register"]
