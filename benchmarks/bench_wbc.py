"""Benchmark: one whole-body controller tick (target median ≤ 150 µs, p99 ≤ 400 µs).

A tick is :meth:`WholeBodyController.compute`: Configuration (Pinocchio) + task/constraint
assembly + every priority level. The states are a balancing robot's (nominal posture, small
random joint and base motion, spinning wheels), 90 % double support and 10 % single support
(swing wheel task active). ``breakdown_us`` holds the medians of ``last_timing_us``. The same
states are run through both HQP solvers (``solvers``): the nullspace cascade (the default) and
DAQP's hierarchical mode.
"""

from __future__ import annotations

import gc
import json
import platform
import time

import numpy as np
import pinocchio as pin

from rollwalk.planning.references import ContactPhase, TaskReferences
from rollwalk.robot.model import RobotModel
from rollwalk.robot.state import RobotState, state_from_qv
from rollwalk.wbc import WBCConfig, WholeBodyController


def _stats(us: list[float] | np.ndarray) -> dict:
    us = np.asarray(us)
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99)), "n": int(us.size)}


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


def _bench(robot: RobotModel, config: WBCConfig, states, repeats: int) -> dict:
    wbc = WholeBodyController(robot, config)
    for state, refs in states[:50]:  # warm-up
        wbc.compute(state, refs)
    totals: list[float] = []
    parts: dict[str, list[float]] = {}
    gc_was_enabled = gc.isenabled()
    gc.disable()  # a real-time loop would not collect mid-tick either
    try:
        for _ in range(repeats):
            for state, refs in states:
                t0 = time.perf_counter()
                wbc.compute(state, refs)
                totals.append((time.perf_counter() - t0) * 1e6)
                for key, value in wbc.last_timing_us.items():
                    if key != "total":
                        parts.setdefault(key, []).append(value)
    finally:
        if gc_was_enabled:
            gc.enable()
    return {
        "wbc_tick_us": _stats(totals),
        "breakdown_us": {key: float(np.median(values)) for key, values in parts.items()},
        "qp_failures": wbc.qp_failures,
        "level_skips": wbc.level_skips,
    }


def run(quick: bool = False, states=None) -> dict:
    """Median/p99 of the WBC tick [µs] and its breakdown; ``states``: (RobotState,
    TaskReferences) pairs to replay (default: :func:`default_states`)."""
    robot = RobotModel.default()
    if states is None:
        states = default_states(robot, 200 if quick else 1000)
    repeats = 1 if quick else 3
    results = {
        name: _bench(robot, WBCConfig(solver=name), states, repeats)
        for name in ("cascade", "daqp_hierarchical")
    }
    main = results["cascade"]
    return {
        "wbc_tick_us": main["wbc_tick_us"],
        "breakdown_us": main["breakdown_us"],
        "qp_failures": main["qp_failures"],
        "solvers": results,
        "target_us": {"median": 150.0, "p99": 400.0},
        "machine": {
            "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(),
            "node": platform.node(),
        },
    }


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    print(json.dumps(run(quick=args.quick), indent=2))
