"""Benchmark: one simulator control tick (``set_torques`` + ``step``: 1 kHz control on a 1 ms physics step),
and the backend's read paths the loop calls (``read_sensors``, ``ground_truth``, and at the
referee's rate ``referee_contacts`` where the backend has it (MuJoCo: the classification and the
slip in one compiled call), else ``contacts`` and ``wheel_contact_slip``).

The ticks are those of a real closed-loop run (``rolling`` by default), taken from the run's
``sim_us`` log channel: the contacts, speeds and torques are the controller's, not a
contrived drop test. ``sim_step_us`` has one ``{median, p99, n}`` per simulator; ``sim_io_us``
one per simulator and read method, timed inside such a run.
"""

from __future__ import annotations

import time

import numpy as np

from rollwalk.benchmarks import script_main, stats_us
from rollwalk.benchmarks.closed_loop import SIMULATORS, measure_run, scenario_config
from rollwalk.robot.spec import DEFAULT_ROBOT

IO_METHODS = ("read_sensors", "ground_truth", "contacts", "wheel_contact_slip", "referee_contacts")


def io_methods(backend) -> tuple[str, ...]:  # noqa: ANN001
    """The :data:`IO_METHODS` the closed loop calls on ``backend`` (``ClosedLoop._classify_contacts``:
    ``referee_contacts`` where the backend has it, instead of ``contacts`` and ``wheel_contact_slip``)."""
    if hasattr(backend, "referee_contacts"):
        return ("read_sensors", "ground_truth", "referee_contacts")
    return ("read_sensors", "ground_truth", "contacts", "wheel_contact_slip")


def step_stats(sim_us: np.ndarray) -> dict:
    """``{median, p99, n}`` [µs] of a run's per-tick simulator cost (its ``sim_us`` log channel)."""
    return stats_us(sim_us[np.isfinite(sim_us)])


def measure_io(scenario: str, sim: str, duration_s: float, robot: str = DEFAULT_ROBOT) -> dict:
    """``{method: {median, p99, n}}`` [µs] of the backend's read methods the loop calls
    (:func:`io_methods`), each call timed inside a closed-loop run of ``scenario`` in ``sim``
    (the loop calls them itself: sensors and ground truth every tick, the contacts and slip at
    the referee rate)."""
    from rollwalk.loop import ClosedLoop

    loop = ClosedLoop(scenario_config(scenario, sim, duration_s, robot))
    times: dict[str, list[float]] = {name: [] for name in io_methods(loop.sim)}

    def timed(name: str, method):
        samples = times[name]
        clock = time.perf_counter

        def call(*args, **kwargs):
            t0 = clock()
            result = method(*args, **kwargs)
            samples.append((clock() - t0) * 1e6)
            return result

        return call

    for name in times:  # instance attributes shadow the methods for this run only
        setattr(loop.sim, name, timed(name, getattr(loop.sim, name)))
    try:
        loop.run()
    finally:
        loop.close()
    return {name: stats_us(values) for name, values in times.items()}


def run(quick: bool = False, scenario: str = "rolling") -> dict:
    """``sim_step_us[sim]`` and ``sim_io_us[sim][method]`` from ``scenario`` runs in each simulator
    (0.3 s with ``quick``, else 3 s)."""
    duration = 0.3 if quick else 3.0
    out, io = {}, {}
    for sim in SIMULATORS:
        _, sim_us = measure_run(scenario, sim, duration)
        out[sim] = step_stats(sim_us)
        io[sim] = measure_io(scenario, sim, duration)
    return {"sim_step_us": out, "sim_io_us": io}


def main() -> None:
    script_main(run, __doc__.splitlines()[0])


if __name__ == "__main__":
    main()
