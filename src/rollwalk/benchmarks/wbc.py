"""Benchmark: one whole-body controller tick (target median ≤ 150 µs, p99 ≤ 400 µs).

A tick is :meth:`WholeBodyController.compute`: Configuration (Pinocchio) + task/constraint
assembly + every priority level. The ticks replay given (state, references) pairs — ``rollwalk
bench`` records them from real closed-loop runs (:func:`rollwalk.benchmarks.closed_loop.record_wbc_inputs`);
without them, :func:`default_states` makes a balancing robot's (nominal posture, small random joint
and base motion, spinning wheels), 90 % double support and 10 % single support (swing wheel task
active). ``breakdown_us`` holds the medians of ``last_timing_us``. The same states are run through
both HQP solvers (``solvers``): the nullspace cascade (the default) and DAQP's hierarchical mode.
"""

from __future__ import annotations

import gc
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import pinocchio as pin

from rollwalk.benchmarks import script_main, stats_us
from rollwalk.references import ContactPhase, TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.robot.state import RobotState, state_from_qv
from rollwalk.wbc import WBCConfig, WholeBodyController


def default_states(robot: RobotModel, n: int, seed: int = 0) -> list[tuple[RobotState, TaskReferences]]:
    """``n`` (state, references) pairs near the balanced stand, 10 % in single support."""
    rng = np.random.default_rng(seed)
    nominal = robot.nominal_joint_positions()
    q0 = robot.nominal_configuration()
    base_quat = q0[3:7]
    out = []
    for k in range(n):
        joints = nominal + rng.normal(scale=0.05, size=robot.num_actuated)
        for w in robot.wheel_joint_indices:
            joints[w] = rng.uniform(-np.pi, np.pi)
        q = robot.configuration(q0[0:3] + rng.normal(scale=0.01, size=3), base_quat, joints)
        v = rng.normal(scale=0.2, size=robot.nv)
        for w in robot.wheel_joint_indices:
            v[robot.actuated_idx_v[w]] = rng.normal(scale=10.0)
        state = state_from_qv(robot, k * 1e-3, q, v)
        refs = TaskReferences(
            phase=ContactPhase.LS if k % 10 == 9 else ContactPhase.DS,
            com_position_world=state.com_position_world + rng.normal(scale=0.01, size=3),
            com_acceleration_world=rng.normal(scale=0.5, size=3),
            base_rotation_world=pin.Quaternion(base_quat).toRotationMatrix(),
            wheel_centre_position_world=state.wheel_centre_position_world.copy(),
            wheel_centre_acceleration_world=rng.normal(scale=0.5, size=(2, 3)),
        )
        out.append((state, refs))
    return out


@dataclass
class TickTimes:
    """Raw timings of replayed WBC ticks: ``total_us`` (one per tick) and ``parts_us`` (each
    ``last_timing_us`` entry but the total, one value per tick) [µs]."""

    total_us: list[float] = field(default_factory=list)
    parts_us: dict[str, list[float]] = field(default_factory=dict)
    qp_failures: int = 0
    level_skips: int = 0

    def extend(self, other: TickTimes) -> None:
        """Append ``other``'s ticks (another replay) to these."""
        self.total_us += other.total_us
        for key, values in other.parts_us.items():
            self.parts_us.setdefault(key, []).extend(values)
        self.qp_failures += other.qp_failures
        self.level_skips += other.level_skips

    def summary(self) -> dict:
        """``wbc_tick_us`` stats, ``breakdown_us`` medians, failure and skip counts."""
        return {
            "wbc_tick_us": stats_us(self.total_us),
            "breakdown_us": {key: float(np.median(values)) for key, values in self.parts_us.items()},
            "qp_failures": self.qp_failures,
            "level_skips": self.level_skips,
        }


def time_controller(
    robot: RobotModel,
    config: WBCConfig,
    states: Sequence[tuple[RobotState, TaskReferences]],
    repeats: int,
    warmup: int = 50,
) -> TickTimes:
    """Replay ``states`` ``repeats`` times (in order) through a fresh controller, garbage collector off."""
    wbc = WholeBodyController(robot, config)
    for state, refs in states[:warmup]:
        wbc.compute(state, refs)
    failures0, skips0 = wbc.qp_failures, wbc.level_skips  # count the timed ticks only
    times = TickTimes()
    gc_was_enabled = gc.isenabled()
    gc.disable()  # a real-time loop would not collect mid-tick either
    try:
        for _ in range(repeats):
            for state, refs in states:
                t0 = time.perf_counter()
                wbc.compute(state, refs)
                times.total_us.append((time.perf_counter() - t0) * 1e6)
                for key, value in wbc.last_timing_us.items():
                    if key != "total":
                        times.parts_us.setdefault(key, []).append(value)
    finally:
        if gc_was_enabled:
            gc.enable()
    times.qp_failures = wbc.qp_failures - failures0
    times.level_skips = wbc.level_skips - skips0
    return times


SOLVERS = ("cascade", "daqp_hierarchical")


def run(quick: bool = False, states=None, config: WBCConfig | None = None) -> dict:
    """Median/p99 of the WBC tick [µs] and its breakdown; ``states``: (RobotState,
    TaskReferences) pairs to replay (default: :func:`default_states`); ``config``: the
    controller's configuration (default: ``WBCConfig()``; its solver is the headline figure)."""
    robot = RobotModel.default()
    if states is None:
        states = default_states(robot, 200 if quick else 1000)
    config = WBCConfig() if config is None else config
    repeats = 1 if quick else 3
    results = {
        name: time_controller(robot, replace(config, solver=name), states, repeats).summary()
        for name in SOLVERS
    }
    main = results[config.solver]
    return {
        "wbc_tick_us": main["wbc_tick_us"],
        "breakdown_us": main["breakdown_us"],
        "qp_failures": main["qp_failures"],
        "solvers": results,
        "target_us": {"median": 150.0, "p99": 400.0},
    }


def main() -> None:
    script_main(run, __doc__.splitlines()[0])


if __name__ == "__main__":
    main()
