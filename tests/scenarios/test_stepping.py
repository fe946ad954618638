"""Stepping scenarios in closed loop (estimator, both simulators, same controller and gains).

Each run is the registered scenario with its own pass criteria (``metrics["success"]``); the
variants move the obstacle, and the log must show the automatic switch at the right place.
"""

from __future__ import annotations

import numpy as np
import pytest

from rollwalk.loop import run_scenario
from rollwalk.metrics import PHASE_CODES
from rollwalk.scenarios import get_scenario

pytestmark = pytest.mark.slow

SIMS = ("mujoco", "pybullet")


def _run(name: str, sim: str, **changes):
    scenario = get_scenario(name)
    config = scenario.defaults()
    config.sim = sim
    for key, value in changes.items():
        section, field = key.split("__")
        setattr(getattr(config, section), field, value)
    return run_scenario(scenario, config), config


def _summary(metrics) -> str:
    keys = (
        "failure_reasons",
        "steps",
        "min_speed_after_reaching",
        "obstacle_contacts",
        "trench_drops",
        "max_abs_yaw_rad",
        "lateral_shift",
        "final_x",
    )
    return ", ".join(f"{k}={metrics.get(k)}" for k in keys)


def _swing_over(log, wheel: int, x_start: float, x_end: float) -> np.ndarray:
    """Per tick: the wheel centre is over [x_start, x_end] (rows where it is)."""
    x = log["wheel_centre_true"][:, wheel, 0]
    return (x >= x_start) & (x <= x_end)


@pytest.mark.parametrize("sim", SIMS)
def test_hybrid_obstacle_passes(sim):
    result, config = _run("hybrid-obstacle", sim)
    m = result.metrics
    assert m["success"], _summary(m)
    assert m["steps"] == 1  # one hybrid step: only the blocked (left) wheel leaves the ground


@pytest.mark.parametrize(("sim", "distance", "side"), [("mujoco", 10.0, "right"), ("pybullet", 9.0, "left")])
def test_hybrid_obstacle_switch_follows_the_obstacle(sim, distance, side):
    """Another distance and side: the supervisor times the swing of *that* wheel over the box."""
    result, config = _run("hybrid-obstacle", sim, obstacle__distance=distance, obstacle__side=side)
    m = result.metrics
    assert m["success"], _summary(m)
    log = result.log
    wheel = 0 if side == "left" else 1
    swing_phase = PHASE_CODES["RS"] if side == "left" else PHASE_CODES["LS"]
    over = _swing_over(log, wheel, distance, distance + config.obstacle.size_x)
    assert over.any()
    phase = log["phase"].ravel().astype(int)
    # the whole time the wheel centre is above the box it is the swinging wheel, well above its top
    assert np.all(phase[over] == swing_phase)
    z_bottom = log["wheel_centre_true"][over, wheel, 2] - config.planner.wheel_radius
    assert z_bottom.min() > config.obstacle.height
    # and the episode happened there, not somewhere else: stepping only near the box
    stepping = phase != PHASE_CODES["DS"]
    x_stepping = log["wheel_centre_true"][stepping, wheel, 0]
    assert x_stepping.min() > distance - 1.5 and x_stepping.max() < distance + config.obstacle.size_x + 1.5


@pytest.mark.parametrize("sim", SIMS)
def test_hybrid_trench_passes(sim):
    result, config = _run("hybrid-trench", sim)
    m = result.metrics
    assert m["success"], _summary(m)
    log = result.log
    over = _swing_over(log, 0, config.trench.distance, config.trench.distance + config.trench.width)
    phase = log["phase"].ravel().astype(int)
    assert over.any() and np.all(phase[over] == PHASE_CODES["RS"])  # left wheel in the air over it


@pytest.mark.parametrize("sim", SIMS)
def test_hybrid_barrier_passes(sim):
    """The paper's way: the continuous hybrid gait with a lateral command shifts the robot past
    the wall at 5 m (no DS between the steps, no steering), then it rolls on."""
    result, config = _run("hybrid-barrier", sim)
    m = result.metrics
    assert m["success"], _summary(m)
    assert m["shift_duration_s"] <= config.criteria.max_shift_duration_s
    log = result.log
    phase = log["phase"].ravel().astype(int)
    stepping = np.flatnonzero(phase != PHASE_CODES["DS"])
    assert m["steps"] >= 4 and np.all(np.diff(stepping) == 1)  # one window, no DS between steps
    # the stepping is over before the wall: the whole robot is already clear of it
    x = log["com_position_true"][:, 0]
    assert x[stepping].max() < config.barrier.distance - 0.3
    assert phase[-1] == PHASE_CODES["DS"]


def test_hybrid_barrier_by_single_steps():
    """``barrier.method=single-steps``: single hybrid steps separated by rolling DS."""
    result, config = _run("hybrid-barrier", "mujoco", barrier__method="single-steps", barrier__distance=22.0)
    m = result.metrics
    assert m["success"], _summary(m)
    phase = result.log["phase"].ravel().astype(int)
    starts = np.flatnonzero((phase[1:] != PHASE_CODES["DS"]) & (phase[:-1] == PHASE_CODES["DS"]))
    assert len(starts) == m["steps"] >= 2  # every episode a single step back to rolling DS


@pytest.mark.parametrize(("sim", "forward", "lateral"), [("mujoco", 0.1, 0.1), ("pybullet", 0.0, -0.15)])
def test_walking_follows_a_velocity_command(sim, forward, lateral):
    """``--speed v_x* --set command.lateral_speed=v_y*``: the scenario passes, judged from the
    log on the mean CoM velocity over the second half (each axis within 0.05 m/s of v*), the
    heading, the steps and the locked wheels (docs/architecture.md, "Walking with a velocity
    command", has the grid over commands, seeds and both simulators)."""
    result, config = _run("walking", sim, command__speed=forward, command__lateral_speed=lateral)
    m = result.metrics
    assert m["success"], _summary(m) + f", velocity={m['walk_mean_velocity']}"
    vx, vy = m["walk_mean_velocity"]
    assert vx == pytest.approx(forward, abs=0.05) and vy == pytest.approx(lateral, abs=0.05)


@pytest.mark.parametrize("sim", SIMS)
def test_walking_passes(sim):
    """Walking in place on locked wheels (point feet) for the scenario's 9 s: ≥ 20 steps, no
    fall, the mean CoM velocity within 0.05 m/s of 0, wheels turned < 0.5 rad; once stepping
    starts, single support only, alternating sides (the paper's walking, Fig. 3 and 10)."""
    result, _ = _run("walking", sim)
    m = result.metrics
    assert m["success"], _summary(m) + f", com_drift={m['com_drift']}, wheel={m['max_wheel_rotation_rad']}"
    assert m["steps"] >= 20 and m["qp_failures"] == 0
    log = result.log
    phase = log["phase"].ravel().astype(int)
    stepping = np.flatnonzero(phase != PHASE_CODES["DS"])
    after = phase[stepping[0] :]
    assert np.all(after != PHASE_CODES["DS"])  # no double support between the steps
    changes = after[np.flatnonzero(np.diff(after)) + 1]
    assert np.all(changes[1:] != changes[:-1])  # LS, RS, LS, ...
