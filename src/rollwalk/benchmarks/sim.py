"""Benchmark: one simulator control tick (``set_torques`` + ``step``: 1 kHz control on a 1 ms physics step).

The ticks are those of a real closed-loop run (``rolling`` by default), taken from the run's
``sim_us`` log channel: the contacts, speeds and torques are the controller's, not a
contrived drop test. ``sim_step_us`` has one ``{median, p99, n}`` per simulator.
"""

from __future__ import annotations

import numpy as np

from rollwalk.benchmarks import script_main, stats_us
from rollwalk.benchmarks.closed_loop import SIMULATORS, measure_run


def step_stats(sim_us: np.ndarray) -> dict:
    """``{median, p99, n}`` [µs] of a run's per-tick simulator cost (its ``sim_us`` log channel)."""
    return stats_us(sim_us[np.isfinite(sim_us)])


def run(quick: bool = False, scenario: str = "rolling") -> dict:
    """``sim_step_us[sim]`` from a ``scenario`` run in each simulator (0.3 s with ``quick``, else 3 s)."""
    duration = 0.3 if quick else 3.0
    out = {}
    for sim in SIMULATORS:
        _, sim_us = measure_run(scenario, sim, duration)
        out[sim] = step_stats(sim_us)
    return {"sim_step_us": out}


def main() -> None:
    script_main(run, __doc__.splitlines()[0])


if __name__ == "__main__":
    main()
