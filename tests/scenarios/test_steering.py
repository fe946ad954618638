"""Closed-loop steering, judged from the log (true state): turning in place and turning while
rolling, in both simulators (the full S-curve is ``rollwalk run steering``)."""

from __future__ import annotations

import numpy as np
import pytest

from rollwalk.config import apply_overrides
from rollwalk.loop import run_scenario
from rollwalk.metrics import heading_frame_velocity, yaw_rate
from rollwalk.scenarios import get_scenario
from rollwalk.scenarios.steering import SteeringProfile, segments


def _run(name: str, sim: str, overrides: list[str]):
    scenario = get_scenario(name)
    config = scenario.defaults()
    apply_overrides(config, [f"sim={sim}", *overrides])
    return run_scenario(scenario, config)


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
def test_turning_in_place(sim):
    result = _run("stand", sim, ["command.yaw_rate=1.0", "duration_s=3.0"])
    log = result.metrics, result.log
    metrics, log = log
    assert not metrics["fell"]
    t = log["time"].ravel()
    window = t >= 1.5  # the command starts at 0.5 s
    assert np.mean(yaw_rate(log)[window]) == pytest.approx(1.0, abs=0.05)
    assert metrics["com_drift"] < 0.05  # it turns on the spot


def test_turning_while_rolling():
    result = _run("rolling", "mujoco", ["command.yaw_rate=0.5", "duration_s=4.5"])
    metrics, log = result.metrics, result.log
    assert not metrics["fell"]
    t = log["time"].ravel()
    window = t >= 2.5
    assert np.mean(yaw_rate(log)[window]) == pytest.approx(0.5, abs=0.05)
    forward = heading_frame_velocity(log)[window, 0]
    assert np.mean(forward) == pytest.approx(1.0, abs=0.06)
    assert abs(metrics["final_yaw_rad"]) > 1.0  # it has turned (yaw wraps at ±π)


def test_the_steering_profile():
    config = get_scenario("steering").defaults()
    segs = segments(config)
    assert [s.name for s in segs] == ["straight", "left", "right", "straight again", "stop", "turn in place"]
    profile = SteeringProfile(config)
    for seg in segs:
        mid = 0.5 * (seg.start_s + seg.end_s)
        np.testing.assert_allclose(profile.command(mid, None, None), [seg.speed, 0.0, seg.yaw_rate])
    assert profile.command(0.0, None, None)[0] == 0.0
    # the speed ramps at command.ramp_acceleration into the first segment
    ramp_mid = 0.5 * (config.command.start_s + segs[0].start_s)
    assert profile.command(ramp_mid, None, None)[0] == pytest.approx(0.5 * config.command.speed)
