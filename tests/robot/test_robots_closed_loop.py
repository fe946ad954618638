"""Upkie and Cookie in closed loop, judged from the log: they stand (both simulators) and roll.
Skipped when their description packages are not installed (``pip install 'rollwalk[robots]'``).
Before the cascade merged their nearly-dependent lateral rolling rows (``wbc.hard_rank_tolerance``)
both fell standing in PyBullet within 1–2 s."""

from __future__ import annotations

import numpy as np
import pytest
from robot_helpers import load_or_skip

from rollwalk.runs import run_config
from rollwalk.scenarios import get_scenario

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("sim", ["mujoco", "pybullet"])
@pytest.mark.parametrize("name", ["upkie", "cookie"])
def test_stands(name: str, sim: str) -> None:
    load_or_skip(name)
    scenario = get_scenario("stand")
    config = scenario.defaults()
    config.robot, config.sim, config.duration_s = name, sim, 3.0
    metrics = run_config(scenario, config)
    assert not metrics["fell"] and metrics["non_wheel_contacts"] == 0
    assert metrics["com_drift"] < 0.05  # [m]
    assert metrics["max_tilt_rad"] < 0.15


def test_upkie_rolls_to_1_m_s() -> None:
    load_or_skip("upkie")
    scenario = get_scenario("rolling")
    config = scenario.defaults()
    config.robot, config.duration_s = "upkie", 4.5
    metrics = run_config(scenario, config)
    assert metrics["success"], metrics["failure_reasons"]
    assert metrics["rise_time_s"] <= 1.5 and metrics["speed_error"] <= 0.03
    assert np.isfinite(metrics["mean_speed"])
