"""Benchmarks of the real code paths, run by ``rollwalk bench``.

Each module measures one part and returns ``{key: {"median": µs, "p99": µs, "n": reps}}``:

* :mod:`~rollwalk.benchmarks.planning` — footstep QP, LQR, rolling MPC, planner tick;
* :mod:`~rollwalk.benchmarks.estimation` — one state-estimator tick;
* :mod:`~rollwalk.benchmarks.wbc` — one whole-body-controller tick (replayed states);
* :mod:`~rollwalk.benchmarks.closed_loop` — whole closed-loop runs (real-time factor, per-stage
  costs) and the recording of a run's (state, references) pairs for the WBC benchmark;
* :mod:`~rollwalk.benchmarks.sim` — one simulator control tick, from a closed-loop run.

The suite itself (targets, table) is :mod:`rollwalk.bench`. The scripts in the repository's
``benchmarks/`` folder are thin wrappers around these modules.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import sys
from collections.abc import Iterable
from importlib import metadata

import numpy as np

# distribution name → label in the report
_VERSIONED = (
    ("numpy", "numpy"),
    ("pin", "pinocchio"),
    ("mujoco", "mujoco"),
    ("pybullet", "pybullet"),
    ("proxsuite", "proxsuite"),
    ("daqp", "daqp"),
    ("scipy", "scipy"),
    ("rollwalk", "rollwalk"),
)


def stats_us(values_us: Iterable[float]) -> dict:
    """``{"median", "p99", "n"}`` of durations given in µs (median/p99 in µs, ``n`` samples)."""
    us = np.asarray(list(values_us) if not isinstance(values_us, np.ndarray) else values_us, dtype=float)
    if us.size == 0:
        return {"median": float("nan"), "p99": float("nan"), "n": 0}
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99)), "n": int(us.size)}


def stats_s(values_s: Iterable[float]) -> dict:
    """:func:`stats_us` of durations given in seconds."""
    return stats_us(np.asarray(list(values_s) if not isinstance(values_s, np.ndarray) else values_s) * 1e6)


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _load_average() -> float | None:
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):  # not on Unix
        return None


def machine_info() -> dict:
    """The machine the benchmarks ran on: CPU model, cores, Python and library versions, UTC date."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count()
    versions = {}
    for dist, label in _VERSIONED:
        try:
            versions[label] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            versions[label] = None
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "arch": platform.machine(),
        "os": f"{platform.system()} {platform.release()}",
        "load_average_1min": _load_average(),  # other work on the machine skews every figure
        "python": platform.python_version(),
        **versions,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


def script_main(run, description: str) -> None:
    """Command line of one benchmark module: ``[--quick]``, prints ``run(quick)`` and the machine as JSON."""
    import argparse

    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args()
    result = run(quick=args.quick)
    result["machine"] = machine_info()
    json.dump(result, sys.stdout, indent=2)
    sys.stdout.write("\n")
