"""Upkie and Cookie in closed loop, judged from the log: they stand (both simulators) and roll.
Skipped when their description packages are not installed (``pip install 'rollwalk[robots]'``).
Before the cascade merged their nearly-dependent lateral rolling rows (``wbc.hard_rank_tolerance``)
both fell standing in PyBullet within 1–2 s."""

from __future__ import annotations

import numpy as np
import pytest
from robot_helpers import load_or_skip

from rollwalk.robot.catalog import figures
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


@pytest.mark.parametrize("sim", ["pybullet", "mujoco"])
@pytest.mark.parametrize("name", ["upkie", "cookie"])
def test_turns_on_its_wheels(name: str, sim: str) -> None:
    """Upkie has no hip yaw: it turns by rolling its wheels at different speeds, which it can only
    while they share one axle line (``coaxial_wheels``, its robot layer). Rolling at 1 m/s and
    turning at 0.5 rad/s, judged from the log on the simulator's state: the yaw rate follows, the
    wheels stay on one axle line, the load moves to the outer wheel, no fall. Without the task
    (and on the URDF's cylinder) this run fell at 2.39 s in PyBullet, the wheels coming apart
    along x; MuJoCo needs the round tyre of Upkie's spec as well: on the URDF's cylinder (its two
    rims hold the pivot) this run fell at 0.81 s (docs/robots.md "Steering"). Cookie's flat
    tyre turns in MuJoCo on its contact patch (``[wheels] contact = "patch"``): on the rims it
    stuck and slipped (0.18–1.9 rad/s RMS yaw-rate error in the S-curve's left turn)."""
    from rollwalk.loop import ClosedLoop

    load_or_skip(name)
    scenario = get_scenario("rolling")
    config = scenario.defaults()
    config.robot, config.sim, config.duration_s = name, sim, 3.0
    config.command.yaw_rate = 0.5  # [rad/s], from command.start_s (slewed at 2 rad/s²)
    loop = ClosedLoop(config, scenario=scenario)
    try:
        log = loop.run()
        loop.derive_truth(log)  # the simulator's state in the log's truth channels
    finally:
        loop.close()
    assert not loop.fall_reason, loop.fall_reason
    t = log["time"].ravel()
    late = t >= 2.0
    yaw = log["base_rpy_true"][:, 2]
    yaw_rate = np.gradient(np.unwrap(yaw), t)
    assert abs(np.mean(yaw_rate[late]) - 0.5) < 0.03  # [rad/s]
    # and steadily: on the rims Cookie's MuJoCo yaw rate sticks and slips (RMS error 0.060
    # rad/s over 2–3 s of the same command, mean 0.500)
    assert np.sqrt(np.mean((yaw_rate[late] - 0.5) ** 2)) < 0.03  # [rad/s]
    # the wheels' offset along the base's forward axis (both axles are the base's y axis)
    offset = log["wheel_centre_true"][:, 0, :2] - log["wheel_centre_true"][:, 1, :2]
    along = offset[:, 0] * np.cos(yaw) + offset[:, 1] * np.sin(yaw)
    # [m] measured: Upkie ≤ 1.9 mm (PyBullet); Cookie 4.3 / 6.1 mm (MuJoCo / PyBullet; its
    # nominal pose starts 1.9 mm off), 2–3 % of its 0.20 m track; before the task Upkie's came
    # 6.4 mm apart in 0.16 s and the QP's wheel loads jumped (docs/robots.md "Steering")
    assert np.max(np.abs(along)) < {"upkie": 3e-3, "cookie": 8e-3}[name]
    # turning left, the CoM accelerates toward the centre at a = ω ẋ; with the CoM over the
    # wheels' midline (no lateral joint to lean it) the roll moment m a h moves load to the
    # outer (right) wheel: f_R − f_L = 2 m a h / track (the WBC's planned forces)
    f = figures(loop.robot)
    speed = np.mean(np.linalg.norm(log["com_velocity_true"][late, :2], axis=1))  # [m/s]
    expected = 2.0 * f["mass"] * 0.5 * speed * f["com_height"] / f["track"]  # [N]
    forces = log["contact_force"][late, :, 2]
    assert np.all(np.isfinite(forces))
    assert np.mean(forces[:, 1] - forces[:, 0]) == pytest.approx(expected, rel=0.3)
