"""The scenario object: one class, in one file, owns everything a named scenario is.

Modelled on dm_control's locomotion ``Task``: the object owns the defaults
(:class:`ScenarioConfig`), the arena (terrain and obstacles), the supervisor (the command and any
hybrid-episode scheduling), the scenario's own figures from the log and the pass criteria. The
runner (:mod:`rollwalk.loop`) calls the hooks in this order::

    config = scenario.prepare(config)      # a copy: default duration, validated
    scenario.check(config)                 # judged runs only: too short → ConfigError
    terrain = scenario.arena(config)       # before the simulator is built
    supervisor = scenario.supervisor(config)
    ... the closed loop runs; each tick: supervisor.command(t, state, gait) ...
    metrics |= scenario.figures(config, log)
    reasons = scenario.judge(metrics, config)   # [] = passed

A scenario is added by subclassing :class:`Scenario` and registering an instance with
:func:`rollwalk.scenarios.register` (docs/scenarios.md).
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING, Any, ClassVar

from rollwalk.errors import ConfigError
from rollwalk.scenarios import parts
from rollwalk.scenarios.scenario import ScenarioConfig

if TYPE_CHECKING:
    from rollwalk.log import TickLog
    from rollwalk.robot.spec import RobotSpec
    from rollwalk.scenarios.parts import Supervisor
    from rollwalk.sim.terrain import Terrain

Metrics = dict[str, Any]


class Scenario:
    """Base class: flat ground, a step (or ramp) of the velocity command, no-fall criteria.

    Subclasses set :attr:`name`, :attr:`summary` and :attr:`duration_s` and override the hooks
    they need (module docstring)."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    duration_s: ClassVar[float] = 5.0  # [s] default duration (see default_duration)
    # locomotion modes the scenario needs of the robot (RobotSpec.modes): "step" lifts a wheel
    modes: ClassVar[tuple[str, ...]] = ("roll",)

    # ------------------------------------------------------------------ configuration
    def configure(self, config: ScenarioConfig) -> None:
        """Set this scenario's defaults on a fresh ``ScenarioConfig`` (in place)."""

    def defaults(self) -> ScenarioConfig:
        """The scenario's default configuration (``duration_s`` None: :meth:`default_duration`)."""
        config = ScenarioConfig(scenario=self.name)
        self.configure(config)
        return config

    def default_duration(self, config: ScenarioConfig) -> float:
        """[s] the run's duration when the user did not set one; may follow the command."""
        return self.duration_s

    def required_duration(self, config: ScenarioConfig) -> tuple[float, str]:
        """([s], why): the shortest run the criteria can judge; 0 when any length will do."""
        return 0.0, ""

    def prepare(self, config: ScenarioConfig) -> ScenarioConfig:
        """A validated copy of ``config`` ready to run (the caller's object is not changed):
        the default duration filled in, the noise seeded by the run's seed."""
        config = copy.deepcopy(config)
        if config.scenario != self.name:
            raise ConfigError(
                f"scenario={config.scenario!r}: the scenario is chosen by the SCENARIO argument "
                f"({self.name!r}), not by --set or the config file"
            )
        self._apply_robot(config)
        if config.duration_s is None:
            config.duration_s = float(self.default_duration(config))
        config.noise.seed = config.seed
        config.validate()
        return config

    def _apply_robot(self, config: ScenarioConfig) -> None:
        """The robot's size-dependent values (:func:`rollwalk.scenarios.robot_layer.apply_robot`) where
        ``config`` holds the shipped defaults; ConfigError when the robot cannot do this scenario."""
        from rollwalk.robot.spec import DEFAULT_ROBOT, load_spec

        if config.robot == DEFAULT_ROBOT and not getattr(config, "_robot_layer", None):
            return  # the shipped robot: the defaults are its own
        spec = load_spec(config.robot)
        refusal = self.robot_refusal(spec)
        if refusal:
            raise ConfigError(refusal)
        from rollwalk.scenarios.robot_layer import apply_robot

        apply_robot(config, self.defaults())

    def robot_refusal(self, spec: RobotSpec) -> str:
        """Why the robot of ``spec`` cannot run this scenario (a mode of :attr:`modes` its
        kinematics do not allow), or "" when it can."""
        missing = [m for m in self.modes if not spec.supports(m)]
        if not missing:
            return ""
        return (
            f"robot {spec.name!r} cannot run {self.name!r}: it needs mode(s) {missing} (stepping "
            f"needs a lateral leg joint); the robot's modes: {list(spec.modes)}"
        )

    def check(self, config: ScenarioConfig) -> None:
        """Raise ConfigError when a judged run of ``config`` could not show what the criteria
        need (e.g. too short to reach the obstacle or the steady state)."""
        need, why = self.required_duration(config)
        if config.duration_s is not None and config.duration_s + 1e-9 < need:
            raise ConfigError(
                f"{self.name}: duration {config.duration_s:g} s is too short to judge: {why} "
                f"(needs ≥ {need:.2f} s; leave --duration out for the default)"
            )

    # ------------------------------------------------------------------ parts of the run
    def arena(self, config: ScenarioConfig) -> Terrain:
        """The simulator's terrain (ground, heightfield, obstacles)."""
        return parts.ground(config)

    def supervisor(self, config: ScenarioConfig) -> Supervisor:
        """The command over time (and any gait scheduling)."""
        return parts.StepCommand(config)

    def figures(self, config: ScenarioConfig, log: TickLog) -> Metrics:
        """Scenario-specific figures from the log (added to the generic metrics)."""
        return {}

    def judge(self, metrics: Metrics, config: ScenarioConfig) -> list[str]:
        """Failure reasons ([] = passed). Subclasses extend this list."""
        reasons = parts.no_fall(metrics, config)
        need, why = self.required_duration(config)
        done = metrics.get("duration_s", 0.0)
        if not metrics.get("fell") and done + 0.5 * config.timing.control_dt < need:
            reasons.append(f"the run lasted {done:.2f} s, too short to judge: {why} (needs ≥ {need:.2f} s)")
        return reasons

    def __repr__(self) -> str:
        return f"<scenario {self.name!r}: {self.summary}>"


def ceil_to(value: float, step: float = 0.5) -> float:
    """``value`` rounded up to a multiple of ``step`` (durations that read well)."""
    return math.ceil(value / step - 1e-9) * step
