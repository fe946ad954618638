"""Closed-loop runs of the rolling scenarios in both simulators, judged from the log.

Same controller and gains in MuJoCo and PyBullet, estimated state (not ground truth). These
are physics tests: each takes seconds of simulation.
"""

from __future__ import annotations

import numpy as np
import pytest

from rollwalk.config import apply_overrides
from rollwalk.loop import run_scenario
from rollwalk.scenarios import get_scenario

SIMS = ("mujoco", "pybullet")


def run(name: str, sim: str, *overrides: str, out_dir=None):
    scenario = get_scenario(name)
    config = scenario.defaults()
    config.sim = sim
    apply_overrides(config, overrides)
    result = run_scenario(scenario, config, out_dir=out_dir)
    assert result.metrics["used_ground_truth"] is False  # the controller ran on the estimator
    assert result.metrics["qp_failures"] == 0
    return result.metrics, result.log


@pytest.mark.slow
@pytest.mark.parametrize("sim", SIMS)
def test_stand_balances_on_the_wheels(sim):
    m, log = run("stand", sim, "duration_s=5")
    assert m["success"], m["failure_reasons"]
    assert m["com_drift"] < 0.05 and m["max_tilt_rad"] < 0.05
    assert m["max_qp_torque_ratio"] <= 1.0 + 1e-6  # the QP's torques (before the clip) within limits
    assert np.all(np.isfinite(log["tau"]))


@pytest.mark.slow
@pytest.mark.parametrize("sim", SIMS)
def test_rolling_reaches_and_holds_one_metre_per_second(sim):
    m, log = run("rolling", sim, "duration_s=6")
    assert m["success"], m["failure_reasons"]
    assert m["rise_time_s"] <= 2.0 and m["speed_error"] <= 0.03
    assert m["max_qp_torque_ratio"] <= 1.0 + 1e-6
    # nonholonomic constraint: the stance wheels roll without slipping (measured in the simulator)
    assert m["mean_stance_slip"] < 0.02
    # the estimator tracks the truth while rolling
    assert m["estimator_com_velocity_rmse"] < 0.1 and m["estimator_com_position_rmse"] < 0.05


@pytest.mark.slow
@pytest.mark.parametrize("sim, seed", [("mujoco", 0), ("pybullet", 2)])  # a terrain each, both simulators
def test_rolling_over_blind_perlin_terrain(sim, seed):
    m, log = run("rolling-terrain", sim, f"seed={seed}", "duration_s=8")
    assert m["success"], m["failure_reasons"]
    assert m["mean_speed"] >= 0.9
    # the terrain really is rough under the robot's path (so the test can fail)
    assert np.ptp(log["ground_height"]) > 0.03


def test_an_interrupted_tick_leaves_no_partial_row():
    from rollwalk.loop import ClosedLoop, finalize_metrics

    scenario = get_scenario("rolling")
    config = scenario.defaults()
    config.duration_s = 0.2
    loop = ClosedLoop(config)
    classify, calls = loop._classify_contacts, [0]

    def interrupted_classify():  # Ctrl-C arrives while the 51st tick's row is being written
        calls[0] += 1
        if calls[0] == 26:  # the referee runs every 2nd tick: ticks 0, 2, ..., 50
            raise KeyboardInterrupt
        return classify()

    loop._classify_contacts = interrupted_classify
    log = loop.run()
    loop.derive_truth(log)
    assert loop.interrupted and log.size == 50
    assert np.all(np.isfinite(log["time"])) and np.all(np.isfinite(log["tau"]))
    m = finalize_metrics(scenario, config, log, loop)  # used to fail on the NaN of a half-written row
    assert not m["success"] and m["duration_s"] > 0
    loop.close()


def test_a_ctrl_c_wrapped_by_a_library_still_interrupts_the_run():
    """numba, compiling a kernel on a cold cache, wraps a Ctrl-C in its own errors: the run is
    then saved as interrupted (exit 130 in the CLI), not aborted as a failure."""
    from rollwalk.loop import ClosedLoop

    config = get_scenario("rolling").defaults()
    config.duration_s = 0.2
    loop = ClosedLoop(config)
    classify, calls = loop._classify_contacts, [0]

    def wrapped_interrupt():
        calls[0] += 1
        if calls[0] == 11:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as interrupt:
                raise RuntimeError("Failed in nopython mode pipeline (step: native lowering)") from interrupt
        return classify()

    loop._classify_contacts = wrapped_interrupt
    log = loop.run()
    assert loop.interrupted and loop.error == "interrupted by the user" and log.size == 20
    loop.close()
    other = ClosedLoop(config)
    other._classify_contacts = lambda: (_ for _ in ()).throw(RuntimeError("a real bug"))
    other.run()
    assert not other.interrupted and "a real bug" in other.error
    other.close()
