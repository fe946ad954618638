"""Benchmark: whole closed-loop runs at 1 kHz (target ≥ 4× real time in MuJoCo).

:func:`measure_run` runs :class:`rollwalk.loop.ClosedLoop` — sim + estimator + gait + planner + WBC
+ log + referee, exactly what ``rollwalk run`` does minus the files — for a scenario and a
simulator, and reports the real-time factor over the simulated time that actually ran (a run
stops early when the robot falls) with the per-stage costs from the run's own log.

:func:`record_wbc_inputs` runs the same loop with the controller's inputs recorded, so that the
WBC benchmark replays the (state, references) pairs of a real run.
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rollwalk.benchmarks import script_main, stats_us
from rollwalk.constants import SIMULATORS
from rollwalk.errors import ScenarioError
from rollwalk.references import TaskReferences
from rollwalk.robot.spec import DEFAULT_ROBOT
from rollwalk.robot.state import RobotState
from rollwalk.scenarios.scenario import ScenarioConfig

# stage of one control tick → its log channel ("sensors_estimator": read_sensors + ground_truth +
# estimator update; "sim": set_torques + step). The rest of a tick ("other_mean_us") is the gait
# update, logging, contact classification and the referee.
STAGE_CHANNELS = {
    "sensors_estimator": "estimator_us",
    "planner": "planner_us",
    "wbc": "wbc_us",
    "sim": "sim_us",
}


class ScenarioUnavailable(LookupError):
    """The scenario is not (yet) in :data:`rollwalk.scenarios.SCENARIOS`, or the robot cannot
    run it (:meth:`Scenario.robot_refusal`: stepping without a lateral leg joint)."""


def scenario_config(name: str, sim: str, duration_s: float, robot: str = DEFAULT_ROBOT) -> ScenarioConfig:
    """The defaults of scenario ``name`` in simulator ``sim`` for ``duration_s`` [s] of simulated
    time on ``robot`` (a known name or a spec path), prepared as ``rollwalk run`` prepares them
    (:meth:`Scenario.prepare`: the robot's size-dependent values).

    Raises :class:`ScenarioUnavailable` when there is no such scenario or the robot cannot run it.
    """
    from rollwalk.robot.spec import load_spec
    from rollwalk.scenarios import get_scenario

    try:
        scenario = get_scenario(name)
    except ScenarioError as exc:
        raise ScenarioUnavailable(str(exc)) from None
    refusal = scenario.robot_refusal(load_spec(robot))
    if refusal:
        raise ScenarioUnavailable(refusal)
    config = scenario.defaults()
    config.scenario = scenario.name
    config.robot = robot
    config.sim = sim
    config.duration_s = duration_s
    return scenario.prepare(config)


@dataclass
class RunFacts:
    """What one closed-loop run did: simulated and wall time, whether and why it stopped early."""

    scenario: str
    sim: str
    requested_s: float  # [s] simulated duration asked for
    simulated_s: float  # [s] simulated duration that ran (ticks run · control_dt)
    wall_s: float  # [s] wall-clock time of ClosedLoop.run
    ticks: int
    fell: bool
    fall_reason: str
    stage_us: dict[str, dict] = field(default_factory=dict)  # per-stage {median, p99, n} [µs]
    cpu_s: float = float("nan")  # [s] CPU time of the loop's thread over ClosedLoop.run
    other_mean_us: float = float("nan")  # [µs] mean per tick of everything but the stages

    @property
    def real_time_factor(self) -> float:
        return self.simulated_s / max(self.wall_s, 1e-9)

    def as_dict(self) -> dict[str, Any]:
        return {
            "real_time_factor": self.real_time_factor,
            "simulated_s": self.simulated_s,
            "requested_s": self.requested_s,
            "wall_s": self.wall_s,
            "ticks": self.ticks,
            "fell": self.fell,
            "fall_reason": self.fall_reason,
            "tick_mean_us": self.wall_s / max(self.ticks, 1) * 1e6,
            # CPU per tick: unlike the wall time, not stretched while other processes hold the core
            "tick_cpu_mean_us": self.cpu_s / max(self.ticks, 1) * 1e6,
            "stage_us": self.stage_us,
            "other_mean_us": self.other_mean_us,
        }


def _facts(loop, log) -> RunFacts:
    config = loop.config
    ticks = log.size
    stage_sum_us = sum(float(np.sum(log[channel])) for channel in STAGE_CHANNELS.values())
    return RunFacts(
        scenario=config.scenario,
        sim=config.sim,
        requested_s=config.duration_s,
        simulated_s=ticks * config.timing.control_dt,
        wall_s=loop.wall_time_s,
        cpu_s=getattr(loop, "cpu_time_s", float("nan")),
        ticks=ticks,
        fell=bool(loop.fall_reason),
        fall_reason=loop.fall_reason,
        stage_us={stage: stats_us(log[channel][:, 0]) for stage, channel in STAGE_CHANNELS.items()},
        other_mean_us=(loop.wall_time_s * 1e6 - stage_sum_us) / max(ticks, 1),
    )


def measure_run(
    name: str, sim: str, duration_s: float, robot: str = DEFAULT_ROBOT
) -> tuple[RunFacts, np.ndarray]:
    """Run scenario ``name`` on ``robot`` in ``sim`` for up to ``duration_s`` [s]; the run's facts and the
    per-tick simulator cost [µs] (``set_torques`` + ``step`` of one control tick).

    Raises :class:`ScenarioUnavailable` when there is no such scenario.
    """
    from rollwalk.loop import ClosedLoop

    loop = ClosedLoop(scenario_config(name, sim, duration_s, robot))
    try:
        log = loop.run()
    finally:
        loop.close()
    return _facts(loop, log), log["sim_us"][:, 0].copy()


class _RecordingController:
    """Stands in for ``ClosedLoop.wbc``: forwards every call to the real controller and keeps a
    copy of each ``compute`` input (the planner and estimator may reuse their output objects)."""

    def __init__(self, controller) -> None:
        self._controller = controller
        self.inputs: list[tuple[RobotState, TaskReferences]] = []

    def compute(self, state: RobotState, refs: TaskReferences) -> np.ndarray:
        self.inputs.append((copy.deepcopy(state), copy.deepcopy(refs)))
        return self._controller.compute(state, refs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._controller, name)


def record_wbc_inputs(
    name: str, sim: str, duration_s: float, robot: str = DEFAULT_ROBOT
) -> tuple[list[tuple[RobotState, TaskReferences]], RunFacts]:
    """The (state, references) pair of every control tick of a real run of scenario ``name`` on ``robot`` in
    ``sim`` (up to ``duration_s`` [s]; fewer when the robot falls), and the run's facts (its
    wall time includes the recording, so its real-time factor is not a benchmark figure).

    Raises :class:`ScenarioUnavailable` when there is no such scenario.
    """
    from rollwalk.loop import ClosedLoop

    loop = ClosedLoop(scenario_config(name, sim, duration_s, robot))
    recorder = _RecordingController(loop.wbc)
    loop.wbc = recorder
    try:
        log = loop.run()
    finally:
        loop.close()
    return recorder.inputs, _facts(loop, log)


SCENARIOS = ("rolling", "hybrid-obstacle")


def run(quick: bool = False) -> dict:
    """``real_time_factor[scenario][sim]``: each run's facts, or ``{"skipped": reason}``."""
    duration = 0.3 if quick else 3.0
    out: dict[str, dict] = {}
    for name in SCENARIOS:
        out[name] = {}
        for sim in SIMULATORS:
            t0 = time.perf_counter()
            try:
                facts, _ = measure_run(name, sim, duration)
            except ScenarioUnavailable as exc:
                out[name] = {"skipped": str(exc)}
                break
            out[name][sim] = facts.as_dict() | {"bench_wall_s": time.perf_counter() - t0}
    return {"real_time_factor": out}


def main() -> None:
    script_main(run, __doc__.splitlines()[0])


if __name__ == "__main__":
    main()
